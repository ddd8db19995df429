"""`lead-hil emulate encoders`: the capture board with its eight MAE2s on a pty, the linkage sweeping
slowly and the handle's buttons pressed now and then (scripted truth)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

from core.description import DhJoint, load
from firmware_emulators.encoder_board import EncoderBoard, EncoderBoardTruth
from hil import arguments
from hil.devices import encoders as device
from hil.emulate import serve_serial_on_pty

DEVICE = device.NAME
HELP = "MAE2 capture board (eight PWM encoders, start/trim buttons), protocol v1"

SWEEP_DEG, SWEEP_HZ = 30.0, 0.2
START_AT, TRIM_AT, BUTTON_EVERY = 1.0, 3.0, 5.0  # s: a 0.2 s press of each, every 5 s


def joint_angles(t: float) -> list[float]:
    """Joint i sweeps +-30 deg at 0.2 Hz with its own phase."""
    return [math.radians(SWEEP_DEG) * math.sin(2 * math.pi * SWEEP_HZ * t + i) for i in range(8)]


def pressed(t: float, at: float) -> bool:
    return t >= at and (t - at) % BUTTON_EVERY < 0.2


def linkage_truth(joints: tuple[DhJoint, ...]) -> Callable[[float], EncoderBoardTruth]:
    def truth(t: float) -> EncoderBoardTruth:
        raw = tuple(j.raw_from_theta(th) for j, th in zip(joints, joint_angles(t), strict=True))
        return EncoderBoardTruth(raw, pressed(t, START_AT), pressed(t, TRIM_AT))
    return truth


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--link", type=arguments.link_path, help="also make this path a symlink to the pty")
    p.add_argument("--robot", type=arguments.config_file, default=None,
                   help="robot description (default: the packaged robot.toml)")
    p.add_argument("--seed", type=arguments.seed, default=0, help="encoder oscillators, phases and noise")
    p.add_argument("--clock-ppm", type=arguments.number(-1000.0, 1000.0), default=0.0,
                   help="board crystal error")


def run(args: argparse.Namespace) -> int:
    robot = load(args.robot) if args.robot else load()
    board = EncoderBoard(seed=args.seed, clock_ppm=args.clock_ppm)
    return serve_serial_on_pty(board, linkage_truth(robot.linkage.joints), args.link, "encoder board")
