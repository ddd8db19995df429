"""World truth (pybullet_world.truth, plain data) -> each emulator's own truth type.

Decisions: the MTi's global frame G is the world's (z up, gravity along -z), so its orientation is the
IMU -> world rotation; the encoder board sees each joint's raw shaft angle wrapped to [0, 2 pi); the
StarGazer's height is that of its optical centre; the right drive is mounted mirrored (docs/can.md), so
its motor's positive direction drives the right wheel backwards.
"""

from __future__ import annotations

import math

import numpy as np

from core.rotations import matrix_to_quat
from firmware_emulators.encoder_board import EncoderBoardTruth
from firmware_emulators.imu_model import ImuTruth as MtiTruth
from firmware_emulators.kinect import DepthTruth as KinectTruth
from firmware_emulators.stargazer import StarGazerTruth
from pybullet_world import truth

TAU = 2 * math.pi


def mti(t: truth.ImuTruth) -> MtiTruth:
    f, w = t.specific_force, t.angular_rate
    q = matrix_to_quat([float(v) for v in np.asarray(t.rotation).ravel()])
    return MtiTruth((float(f[0]), float(f[1]), float(f[2])), (float(w[0]), float(w[1]), float(w[2])),
                    (float(q[0]), float(q[1]), float(q[2]), float(q[3])))


def encoders(t: truth.JointsTruth, start: bool = False, trim: bool = False) -> EncoderBoardTruth:
    return EncoderBoardTruth(tuple(float(a) % TAU for a in t.raw), start, trim)


def laser(t: truth.LaserTruth) -> np.ndarray:
    """The UTM-30LX's 1081 steps are the world's 1081 rays (-135..+135 deg at 0.25 deg)."""
    return np.asarray(t.ranges, dtype=np.float64)


def stargazer(t: truth.PoseTruth) -> StarGazerTruth:
    return StarGazerTruth(t.x, t.y, t.yaw, float(t.stargazer[2]))


def kinect(t: truth.DepthTruth) -> KinectTruth:
    return KinectTruth(np.asarray(t.depth, dtype=np.float64))


def drive_loads(t: truth.WheelsTruth) -> tuple[float, float]:
    """Torque the world applies to each drive's wheel, along the drive's positive direction (N m): the
    world's `load` is what the ground opposes to the wheel's forward torque."""
    return -t.left.load, t.right.load


def wheel_torques(left_drive: float, right_drive: float) -> tuple[float, float]:
    """Each drive's wheel torque (its own sign) -> the world's forward torque per wheel."""
    return left_drive, -right_drive
