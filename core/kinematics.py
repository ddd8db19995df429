"""Kinematics of the 8-joint linkage (eq. 1-3): forward kinematics, geometric Jacobian, DLS inverse.

T = T_1^B T_2^1 ... T_8^7 T_s^8 (eq. 1) with standard DH links T = Rz(theta) Tz(d) Tx(a) Rx(alpha) read from
the robot description. The chain is written once on frame columns, so the same code runs on plain floats
(one pose: ~10 us, half a numpy 4x4 chain) and on numpy arrays (a batch of poses).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from core.description import Linkage
from core.rotations import Mat3, Vec3, euler_zyx, matrix_to_quat, quat_log, quat_mul

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Pose:
    """The IMU (handle) frame in the base frame: position p (eq. 2) and rotation R = C_b^n, row major."""

    p: Vec3
    R: Mat3

    def attitude(self) -> Vec3:
        """(roll, pitch, yaw) of eq. 3 in the standard ZYX convention (see core.rotations.euler_zyx)."""
        return euler_zyx(self.R)


@dataclass(frozen=True)
class Chain:
    """The linkage's constant DH parameters and joint limits, from the robot description."""

    alpha: tuple[float, ...]
    a: tuple[float, ...]
    d: tuple[float, ...]
    lower: FloatArray
    upper: FloatArray
    tool: tuple[float, float, float, float]  # T_s^8 as DH (theta, alpha, a, d)

    @classmethod
    def from_linkage(cls, linkage: Linkage) -> Chain:
        js = linkage.joints
        t = linkage.imu
        return cls(tuple(j.alpha for j in js), tuple(j.a for j in js), tuple(j.d for j in js),
                   np.array([j.lower for j in js]), np.array([j.upper for j in js]),
                   (t.theta, t.alpha, t.a, t.d))

    @property
    def n(self) -> int:
        return len(self.a)


def _link(x: list[Any], y: list[Any], z: list[Any], p: list[Any], c: Any, s: Any,
          ca: float, sa: float, a: float, d: float) -> tuple[list[Any], list[Any], list[Any], list[Any]]:
    """Post-multiply the frame (columns x, y, z, origin p) by Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    x0, x1, x2 = c * x[0] + s * y[0], c * x[1] + s * y[1], c * x[2] + s * y[2]
    y0, y1, y2 = c * y[0] - s * x[0], c * y[1] - s * x[1], c * y[2] - s * x[2]
    z0, z1, z2 = z
    return ([x0, x1, x2], [ca * y0 + sa * z0, ca * y1 + sa * z1, ca * y2 + sa * z2],
            [ca * z0 - sa * y0, ca * z1 - sa * y1, ca * z2 - sa * y2],
            [p[0] + d * z0 + a * x0, p[1] + d * z1 + a * x1, p[2] + d * z2 + a * x2])


def _chain(chain: Chain, c: list[Any], s: list[Any], keep: bool
           ) -> tuple[list[Any], list[Any], list[Any], list[Any], list[tuple[list[Any], list[Any]]]]:
    """Walk the chain; with keep, also return each joint's (axis z_{i-1}, origin o_{i-1}) for the Jacobian."""
    x: list[Any] = [1.0, 0.0, 0.0]
    y: list[Any] = [0.0, 1.0, 0.0]
    z: list[Any] = [0.0, 0.0, 1.0]
    p: list[Any] = [0.0, 0.0, 0.0]
    axes = []
    for i in range(chain.n):
        if keep:
            axes.append((z, p))
        al = chain.alpha[i]
        x, y, z, p = _link(x, y, z, p, c[i], s[i], math.cos(al), math.sin(al), chain.a[i], chain.d[i])
    th, al, a, d = chain.tool
    x, y, z, p = _link(x, y, z, p, math.cos(th), math.sin(th), math.cos(al), math.sin(al), a, d)
    return x, y, z, p, axes


def _rows(x: list[Any], y: list[Any], z: list[Any]) -> Mat3:
    return (x[0], y[0], z[0], x[1], y[1], z[1], x[2], y[2], z[2])


def fk(chain: Chain, q: ArrayLike) -> Pose:
    """Forward kinematics of one joint vector (rad): the handle pose in the base frame (eq. 1-2)."""
    qs = [float(v) for v in np.asarray(q, dtype=float).ravel()]
    x, y, z, p, _ = _chain(chain, [math.cos(v) for v in qs], [math.sin(v) for v in qs], False)
    return Pose((p[0], p[1], p[2]), _rows(x, y, z))


def fk_jacobian(chain: Chain, q: ArrayLike) -> tuple[Pose, FloatArray]:
    """Pose and the 6x8 geometric Jacobian [linear; angular] of the handle, both in the base frame."""
    qs = [float(v) for v in np.asarray(q, dtype=float).ravel()]
    x, y, z, p, axes = _chain(chain, [math.cos(v) for v in qs], [math.sin(v) for v in qs], True)
    jac = np.empty((6, chain.n))
    for i, (zi, oi) in enumerate(axes):
        rx, ry, rz = p[0] - oi[0], p[1] - oi[1], p[2] - oi[2]
        jac[:, i] = (zi[1] * rz - zi[2] * ry, zi[2] * rx - zi[0] * rz, zi[0] * ry - zi[1] * rx,
                     zi[0], zi[1], zi[2])
    return Pose((p[0], p[1], p[2]), _rows(x, y, z)), jac


def fk_batch(chain: Chain, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """FK of N joint vectors (N x 8): positions (N x 3) and rotations (N x 3 x 3)."""
    qa = np.asarray(q, dtype=float)
    c, s = np.cos(qa.T), np.sin(qa.T)
    ones, zeros = np.ones(len(qa)), np.zeros(len(qa))
    x, y, z, p = [ones, zeros, zeros], [zeros, ones, zeros], [zeros, zeros, ones], [zeros, zeros, zeros]
    for i in range(chain.n):
        al = chain.alpha[i]
        x, y, z, p = _link(x, y, z, p, c[i], s[i], math.cos(al), math.sin(al), chain.a[i], chain.d[i])
    th, al, a, d = chain.tool
    x, y, z, p = _link(x, y, z, p, math.cos(th), math.sin(th), math.cos(al), math.sin(al), a, d)
    rot = np.stack([np.stack(x, -1), np.stack(y, -1), np.stack(z, -1)], axis=-1)
    return np.stack(p, -1), rot


def linkage_twist(chain: Chain, q: ArrayLike, qdot: ArrayLike) -> tuple[Pose, Vec3, Vec3]:
    """The pose, v_b of eq. 8 (the handle's linear velocity relative to the base, J_v qdot, in the handle
    frame: R^T J_v qdot) and the handle's angular velocity relative to the base, J_w qdot, in the base frame
    (the gyro's rate in the base frame minus it is the base's own rate: core.fusion)."""
    pose, jac = fk_jacobian(chain, q)
    v0, v1, v2, w0, w1, w2 = (jac @ np.asarray(qdot, dtype=float)).tolist()
    R = pose.R
    return pose, (R[0] * v0 + R[3] * v1 + R[6] * v2, R[1] * v0 + R[4] * v1 + R[7] * v2,
                  R[2] * v0 + R[5] * v1 + R[8] * v2), (w0, w1, w2)


def pose_error(target: Pose, pose: Pose) -> FloatArray:
    """6-vector [target.p - p; rotation vector of target.R R^T] in the base frame."""
    qt, qc = matrix_to_quat(target.R), matrix_to_quat(pose.R)
    dq = quat_mul(qt, (qc[0], -qc[1], -qc[2], -qc[3]))
    rv = quat_log(dq)
    return np.array([target.p[0] - pose.p[0], target.p[1] - pose.p[1], target.p[2] - pose.p[2], *rv])


@dataclass(frozen=True)
class IkResult:
    q: FloatArray
    converged: bool
    iterations: int
    position_error: float  # m
    rotation_error: float  # rad


def solve_ik(chain: Chain, target: Pose, seed: ArrayLike, *, tol: float = 1e-10, max_iter: int = 100,
             damping: float = 0.02) -> IkResult:
    """Joint angles reaching `target` by damped least squares, from `seed`, within the joint limits.

    The linkage is redundant (8 joints, 6 task coordinates); the minimum-norm steps of
    dq = J^T (J J^T + lambda^2 I)^-1 e stay near the seed, so successive solutions of a trajectory are
    continuous when each is seeded with the previous one.
    """
    q = np.clip(np.asarray(seed, dtype=float), chain.lower, chain.upper)
    eye6 = np.eye(6)
    err = np.zeros(6)
    for it in range(1, max_iter + 1):
        pose, jac = fk_jacobian(chain, q)
        err = pose_error(target, pose)
        if float(err @ err) < tol * tol:
            return IkResult(q, True, it - 1, math.sqrt(float(err[:3] @ err[:3])),
                            math.sqrt(float(err[3:] @ err[3:])))
        # damping fades with the error: robust far away, Gauss-Newton (fast) near the solution
        lam = damping * min(1.0, math.sqrt(float(err @ err)) / 0.05)
        step = jac.T @ np.linalg.solve(jac @ jac.T + (lam * lam + 1e-12) * eye6, err)
        q = np.clip(q + step, chain.lower, chain.upper)
    err = pose_error(target, fk(chain, q))  # the error of the q returned, not of the one before it
    return IkResult(q, False, max_iter, math.sqrt(float(err[:3] @ err[:3])),
                    math.sqrt(float(err[3:] @ err[3:])))
