"""What each emulator is told the physical world is: plain data, no emulator types.

Frames: world (lab corner, z up); robot (floor under the axle, x forward); lead base (= navigation
frame, the Kinect's depth pinhole, sec. 3.1); IMU (T of eq. 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pybullet_world.robot import WheelState

Vec = NDArray[np.float64]


@dataclass(frozen=True)
class JointsTruth:
    """The eight joint angles (rad, DH theta) and the absolute encoder shaft angles (rad, [0, 2 pi))."""

    t: float
    theta: Vec
    raw: Vec


@dataclass(frozen=True)
class ImuTruth:
    """The handle IMU: what an ideal MTi measures, in its own frame, gravity included."""

    t: float
    specific_force: Vec  # m/s^2, a - g: +9.81 along the frame's up at rest
    angular_rate: Vec  # rad/s
    rotation: Vec  # 3x3, IMU frame -> world (z up)
    position: Vec  # world


@dataclass(frozen=True)
class WheelsTruth:
    t: float
    left: WheelState
    right: WheelState


@dataclass(frozen=True)
class PoseTruth:
    """The robot's pose (StarGazer's truth) and its velocity."""

    t: float
    x: float
    y: float
    yaw: float
    position: Vec  # robot frame origin in the world
    rotation: Vec  # 3x3, robot -> world
    velocity: Vec  # world, m/s
    angular_velocity: Vec  # world, rad/s
    stargazer: Vec  # the StarGazer's optical centre in the world


@dataclass(frozen=True)
class LaserTruth:
    """One UTM-30LX scan: ranges (m, inf where nothing is within range) at `angles` (rad, CCW from x)."""

    t: float
    angles: Vec
    ranges: Vec


@dataclass(frozen=True)
class DepthTruth:
    """The Kinect's depth along the optical axis (m, inf where no surface is in range), row 0 at the top."""

    t: float
    depth: NDArray[np.float32]
    fx: float
    fy: float
    cx: float
    cy: float


@dataclass(frozen=True)
class SkeletonTruth:
    """The user's joints in the lead's base frame (m)."""

    t: float
    head: Vec
    left_shoulder: Vec
    right_shoulder: Vec
    torso: Vec
    left_hand: Vec
    right_hand: Vec


@dataclass(frozen=True)
class UserTruth:
    """The user as the metrics see them: pelvis (world), eq. 21 on the true joints, the Kinect's view."""

    t: float
    x: float
    y: float
    heading: float
    speed: float
    distance: float  # m: eq. 21's O_D on the true shoulders and torso, in the lead's base frame
    in_view: bool  # both shoulders and the torso inside the Kinect's field of view and range
    grip: bool
    torso: Vec  # world
