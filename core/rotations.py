"""Rotations: Hamilton quaternions [w, x, y, z] and ZYX Euler angles, on plain floats (fast, no arrays).

A quaternion q maps body to navigation coordinates, R(q) = C_b^n, so the paper's eq. 7 is C_n^b = R(q)^T
and eq. 6, q_dot = 1/2 q (x) omega, takes the body angular rate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

Quat = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]
Mat3 = tuple[float, float, float, float, float, float, float, float, float]  # row major


def quat_mul(a: Sequence[float], b: Sequence[float]) -> Quat:
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


def quat_normalise(q: Sequence[float]) -> Quat:
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def quat_exp(rotvec: Sequence[float]) -> Quat:
    """Unit quaternion of the rotation vector (axis times angle, rad)."""
    x, y, z = rotvec
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-12:
        return quat_normalise((1.0, 0.5 * x, 0.5 * y, 0.5 * z))
    s = math.sin(0.5 * angle) / angle
    return (math.cos(0.5 * angle), s * x, s * y, s * z)


def quat_log(q: Sequence[float]) -> Vec3:
    """Rotation vector of a unit quaternion, angle in [0, pi] (q and -q give the same)."""
    w, x, y, z = q if q[0] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return (2.0 * x, 2.0 * y, 2.0 * z)
    k = 2.0 * math.atan2(s, w) / s
    return (k * x, k * y, k * z)


def quat_to_matrix(q: Sequence[float]) -> Mat3:
    """R(q) = C_b^n (the transpose of eq. 7), row major."""
    q0, q1, q2, q3 = q
    return (1.0 - 2.0 * (q2 * q2 + q3 * q3), 2.0 * (q1 * q2 - q0 * q3), 2.0 * (q1 * q3 + q0 * q2),
            2.0 * (q1 * q2 + q0 * q3), 1.0 - 2.0 * (q1 * q1 + q3 * q3), 2.0 * (q2 * q3 - q0 * q1),
            2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1), 1.0 - 2.0 * (q1 * q1 + q2 * q2))


def matrix_to_quat(m: Sequence[float]) -> Quat:
    """Unit quaternion (w >= 0) of a row-major rotation matrix (Shepperd's method: no loss near 180 deg)."""
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = m
    tr = m00 + m11 + m22
    if tr >= m00 and tr >= m11 and tr >= m22:
        s = 2.0 * math.sqrt(max(1.0 + tr, 0.0))
        q = (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    elif m00 >= m11 and m00 >= m22:
        s = 2.0 * math.sqrt(max(1.0 + m00 - m11 - m22, 0.0))
        q = ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    elif m11 >= m22:
        s = 2.0 * math.sqrt(max(1.0 + m11 - m00 - m22, 0.0))
        q = ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    else:
        s = 2.0 * math.sqrt(max(1.0 + m22 - m00 - m11, 0.0))
        q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
    q = quat_normalise(q)
    return q if q[0] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])


def euler_zyx(m: Sequence[float]) -> Vec3:
    """(roll, pitch, yaw) of R = Rz(yaw) Ry(pitch) Rx(roll), row major.

    Eq. 3 has the right three formulas but calls the pitch formula "roll" (theta), the yaw formula
    "pitch" (psi) and the roll formula "yaw" (phi); we use the standard names and atan2 for all three.
    """
    roll = math.atan2(m[7], m[8])
    pitch = math.atan2(-m[6], math.hypot(m[7], m[8]))
    yaw = math.atan2(m[3], m[0])
    return (roll, pitch, yaw)


def euler_zyx_matrix(roll: float, pitch: float, yaw: float) -> Mat3:
    """Rz(yaw) Ry(pitch) Rx(roll), row major: the inverse of euler_zyx."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
            sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
            -sp, cp * sr, cp * cr)


def as_array(m: Sequence[float]) -> NDArray[np.float64]:
    """A row-major 3x3 tuple as a numpy matrix."""
    return np.array(m, dtype=float).reshape(3, 3)
