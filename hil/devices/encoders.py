"""The MAE2 encoder capture board on the linkage's 8 joints: a serial line, the clock master."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from firmware_emulators.encoder_board import EncoderBoard, EncoderBoardTruth
from hil.devices.base import Build, Device, DeviceSpec
from hil.faults.fault import Fault
from hil.faults.kind import FaultKind, Param
from hil.faults.sensor import SensorFaults
from pybullet_world import truth

NAME = "encoders"
TAU = 2 * math.pi


def joints_truth(t: truth.JointsTruth, start: bool = False, trim: bool = False) -> EncoderBoardTruth:
    """Each joint's raw shaft angle wrapped to [0, 2 pi), and the handle's buttons."""
    return EncoderBoardTruth(tuple(float(a) % TAU for a in t.raw), start, trim)


_CHANNEL = Param("channel", 0, 0, 7, help="the joint's channel, 0..7")
FAULT_KINDS = (
    FaultKind("encoders.stuck", "a channel's encoder stuck at one angle (angle -1: where it was)", (NAME,),
              (_CHANNEL, Param("angle", -1.0, -1.0, TAU, help="rad")), needs_duration=True),
    FaultKind("encoders.glitch", "a channel's PWM captured wrong: a random angle, each reading with "
              "probability p", (NAME,), (_CHANNEL, Param("p", 0.05, 0.0, 1.0)), needs_duration=True),
    FaultKind("encoders.reset", "the capture board resets: its clock, sequence and rate start again",
              (NAME,)),
)


class JointFaults:
    """What the board's inputs see under a stuck encoder or a glitching PWM line (one channel each)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.stuck_at: dict[int, float] = {}  # id(fault) -> the angle it stuck at

    def __call__(self, t: EncoderBoardTruth, f: Fault) -> EncoderBoardTruth:
        i, angles = int(f.params["channel"]), list(t.angles)
        if f.kind == "encoders.stuck":
            given = float(f.params["angle"])
            angles[i] = self.stuck_at.setdefault(id(f), angles[i] if given < 0 else given)
        elif self.rng.random() < float(f.params["p"]):
            angles[i] = float(self.rng.uniform(0.0, TAU))
        return replace(t, angles=tuple(angles))


class Encoders(Device):
    name = NAME
    stream = NAME
    seed_offset = 1
    core_model = "mae2-board-v1"
    fault_kinds = FAULT_KINDS

    def build(self, b: Build, spec: DeviceSpec) -> None:
        w, tr = b.world, b.truth
        board = EncoderBoard(seed=b.seed + self.seed_offset)
        joints = JointFaults(np.random.default_rng((b.seed, 0xE1)))
        faults = b.actors[NAME, NAME] = SensorFaults(joints, lambda f: board.reset(b.now()))
        b.serial(NAME, board,
                 faults.wrap(lambda: joints_truth(tr.get("joints", w.joints), start=b.start_held())))


DEVICE = Encoders()
