"""Sensor models for scripted replays: truth (a pose trajectory) -> timestamped samples as the core gets them.

- Linkage encoders: IK of the scripted hand pose (seeded with the previous solution), then each joint's raw
  angle quantised to the encoder's counts (4096/rev, MAE2 class) and turned back into a joint angle.
- IMU: specific force R^T (p'' - g_n) and body rate from R^T R', by central differences of the trajectory,
  plus white noise of an MTi-class device.
- Kinect: the three skeleton joints at 30 Hz with white noise.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from core.description import RobotDescription
from core.ekf import GRAVITY
from core.kinematics import Chain, Pose, solve_ik
from core.outputs import Skeleton
from core.rotations import matrix_to_quat, quat_log, quat_mul

FloatArray = NDArray[np.float64]
ACCEL_NOISE = 0.02  # m/s^2 per sample at 100 Hz, MTi class
GYRO_NOISE = 0.009  # rad/s per sample at 100 Hz (about 0.5 deg/s), MTi class
SKELETON_NOISE = 0.008  # m per coordinate


def encoder_samples(
    desc: RobotDescription, pose: Callable[[float], Pose], times: FloatArray, seed: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """(true joint angles, quantised joint angles), N x 8, for the poses at `times`."""
    chain = Chain.from_linkage(desc.linkage)
    counts = desc.encoder_resolution
    true = np.empty((len(times), chain.n))
    q = seed
    for i, t in enumerate(times):
        r = solve_ik(chain, pose(float(t)), q, max_iter=100 if i else 2000)
        if not r.converged:
            raise RuntimeError(
                f"t={t:.3f}s: the scripted hand pose is out of the linkage's reach "
                f"({r.position_error * 1000:.1f} mm, {math.degrees(r.rotation_error):.2f} deg)"
            )
        q = true[i] = r.q
    measured = np.empty_like(true)
    for j, joint in enumerate(desc.linkage.joints):
        raw = np.array([joint.raw_from_theta(float(a)) for a in true[:, j]])
        raw = np.floor(raw / (2 * math.pi) * counts) % counts * (2 * math.pi / counts)
        measured[:, j] = [joint.theta_from_raw(float(r)) for r in raw]
    return true, measured


def imu_samples(
    pose: Callable[[float], Pose], times: FloatArray, rng: np.random.Generator, h: float = 1e-4
) -> tuple[FloatArray, FloatArray]:
    """(specific force, angular rate), N x 3 each, in the IMU frame, with white noise."""
    f = np.empty((len(times), 3))
    w = np.empty((len(times), 3))
    for i, t in enumerate(times):
        a, b, c = pose(float(t) - h), pose(float(t)), pose(float(t) + h)
        acc = (np.array(c.p) - 2 * np.array(b.p) + np.array(a.p)) / (h * h)
        R = np.array(b.R).reshape(3, 3)
        f[i] = R.T @ (acc + np.array([0.0, 0.0, GRAVITY]))
        qa, qc = matrix_to_quat(a.R), matrix_to_quat(c.R)
        w[i] = np.array(quat_log(quat_mul((qa[0], -qa[1], -qa[2], -qa[3]), qc))) / (2 * h)
    return f + rng.normal(0.0, ACCEL_NOISE, f.shape), w + rng.normal(0.0, GYRO_NOISE, w.shape)


def skeleton_samples(
    skeleton: Callable[[float], Skeleton], times: FloatArray, rng: np.random.Generator
) -> list[Skeleton]:
    def noisy(p: tuple[float, float, float]) -> tuple[float, float, float]:
        x, y, z = np.array(p) + rng.normal(0.0, SKELETON_NOISE, 3)
        return (float(x), float(y), float(z))

    out = []
    for t in times:
        s = skeleton(float(t))
        out.append(Skeleton(noisy(s.left_shoulder), noisy(s.right_shoulder), noisy(s.torso)))
    return out
