"""`lead-hil emulate mti`: an Xsens MTi on a pty, held in a hand that sways slowly (scripted truth)."""

from __future__ import annotations

import argparse
import math

import numpy as np

from firmware_emulators.imu_model import G, ImuTruth, quat_to_matrix
from firmware_emulators.mti import MODELS, MtiEmulator
from hil import arguments
from hil.devices import mti as device
from hil.emulate import serve_serial_on_pty

DEVICE = device.NAME
HELP = "Xsens MTi (Xbus): MTData2 (mti-300) or the first-generation legacy MTData (mti-1g)"

YAW_AMP, YAW_HZ = math.radians(20.0), 0.2
ROLL_AMP, ROLL_HZ = math.radians(5.0), 0.5


def swaying_hand(t: float) -> ImuTruth:
    """Handle at a fixed place turning yaw(t) about global z, then roll(t) about its own x."""
    wy, wr = 2 * math.pi * YAW_HZ, 2 * math.pi * ROLL_HZ
    yaw, yaw_rate = YAW_AMP * math.sin(wy * t), YAW_AMP * wy * math.cos(wy * t)
    roll, roll_rate = ROLL_AMP * math.sin(wr * t), ROLL_AMP * wr * math.cos(wr * t)
    qz = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    qx = np.array([math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0])
    w1, _, _, z1 = qz
    w2, x2, _, _ = qx
    q = (w1 * w2, w1 * x2, z1 * x2, z1 * w2)  # qz * qx
    rx = quat_to_matrix(qx)
    rate = rx.T @ np.array([0.0, 0.0, yaw_rate]) + np.array([roll_rate, 0.0, 0.0])
    force = quat_to_matrix(np.array(q)).T @ np.array([0.0, 0.0, G])  # at rest in place: f = -g in S
    return ImuTruth(tuple(force), tuple(rate), q)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--link", type=arguments.link_path, help="also make this path a symlink to the pty")
    p.add_argument("--model", choices=sorted(MODELS), default="mti-1g",
                   help="MTi generation (default: the first-generation MTi of the 2012 paper)")
    p.add_argument("--seed", type=arguments.seed, default=0, help="sensor noise seed")
    p.add_argument("--clock-ppm", type=arguments.number(-1000.0, 1000.0), default=0.0,
                   help="device crystal error")


def run(args: argparse.Namespace) -> int:
    device = MtiEmulator(args.model, seed=args.seed, clock_ppm=args.clock_ppm)
    return serve_serial_on_pty(device, swaying_hand, args.link, f"MTi ({args.model})")
