"""The MAE2 encoder capture board on the linkage's 8 joints: a serial line, the clock master."""

from __future__ import annotations

import math

from firmware_emulators.encoder_board import EncoderBoard, EncoderBoardTruth
from hil.devices.base import Build, Device, DeviceSpec
from pybullet_world import truth

NAME = "encoders"
TAU = 2 * math.pi


def joints_truth(t: truth.JointsTruth, start: bool = False, trim: bool = False) -> EncoderBoardTruth:
    """Each joint's raw shaft angle wrapped to [0, 2 pi), and the handle's buttons."""
    return EncoderBoardTruth(tuple(float(a) % TAU for a in t.raw), start, trim)


class Encoders(Device):
    name = NAME
    seed_offset = 1
    core_model = "mae2-board-v1"

    def build(self, b: Build, spec: DeviceSpec) -> None:
        w, tr = b.world, b.truth
        b.serial(NAME, EncoderBoard(seed=b.seed + self.seed_offset),
                 lambda: joints_truth(tr.get("joints", w.joints), start=b.start_held()))


DEVICE = Encoders()
