"""The hand EKF (eq. 4-12): state x = [p_n, v_b, q], IMU prediction, linkage measurement update.

Model (z up in the base frame, g_n = (0, 0, -g)); the accelerometer's specific force is eq. 5's f_b/m:
    p_dot = R(q) v_b                      (eq. 4, R(q) = C_b^n = (C_n^b)^T)
    v_dot = f_b + R(q)^T g_n - w x v_b    (eq. 5)
    q_dot = 1/2 q (x) (0, w)              (eq. 6)

Decisions on the paper's gaps:
- Attitude measurement: a quaternion, sign-aligned with the estimate, so y = x and H = I (10 entries,
  matching R of eq. 12, which is 10x10 with a 4x4 attitude block; eq. 8's Euler y has only 9 entries and
  dtheta/dq is singular at +-90 deg pitch).
- Q of eq. 11 is applied once per IMU period (as the paper does at 100 Hz) and scaled by dt / T_imu, so an
  irregular step keeps the same noise per second.
- x_0 (eq. 10) takes q_0 from the linkage, not the MTi's Euler output: the MTi's yaw is magnetic, the base
  frame's is not.
- mode="discrete" (default): nonlinear propagation, q by the exact exponential of w dt, F = I + A dt with
  the exact quaternion block, P = F P F^T + Q, Joseph-form update, q renormalised, P symmetrised.
- mode="paper": the literal procedure of sec. 3.1: x += A x dt (which drops f_b), P = A P A^T + Q (no dt),
  P -= K H P. Kept so the difference can be measured, not for use; it ignores the base rate (below).
- The paper's base frame is inertial, but it is the robot's and turns with it: the gyro measures the hand's
  rotation in the world, the linkage the rotation relative to the base. The discrete mode takes the base's
  own rate (core.fusion: the gyro minus the linkage's rate) and propagates in the turning frame
  (core/ekf_kernels.dynamics): exact for a rigid rotation of base and hand; the base's linear acceleration
  is left out (its measured size: docs/core-math.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from core import ekf_kernels as kern
from core.description import EkfNoise

GRAVITY = 9.80665  # m/s^2, standard gravity
Mode = Literal["discrete", "paper"]
FloatArray = NDArray[np.float64]


class HandEkf:
    """EKF of the handle's position (base frame), velocity (body frame) and attitude."""

    def __init__(self, noise: EkfNoise, imu_rate_hz: float, mode: Mode = "discrete",
                 gravity: float = GRAVITY) -> None:
        if mode not in ("discrete", "paper"):
            raise ValueError(f"mode must be 'discrete' or 'paper', got {mode!r}")
        self.mode: Mode = mode
        self.gz = -gravity
        self.t_imu = 1.0 / imu_rate_hz
        self.p0 = np.diag(np.repeat(noise.p0, (3, 3, 4)).astype(float))
        self.q_step = np.repeat(noise.q, (3, 3, 4)).astype(float)
        self.r_diag = np.repeat(noise.r, (3, 3, 4)).astype(float)
        self.x = np.array([0.0] * 6 + [1.0, 0.0, 0.0, 0.0])
        self.P = self.p0.copy()
        self._predict = kern.predict_paper if mode == "paper" else kern.predict_discrete
        self._joseph = mode != "paper"
        self._z = np.empty(10)
        self._no_turn = np.zeros(3)

    @property
    def position(self) -> tuple[float, float, float]:
        x = self.x
        return (float(x[0]), float(x[1]), float(x[2]))

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        x = self.x
        return (float(x[6]), float(x[7]), float(x[8]), float(x[9]))

    def initialise(self, p: Sequence[float], q: Sequence[float],
                   v: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """x_0 = [p, v, q], P = P_0 (eq. 10)."""
        self.x = np.array([*p, *v, *q], dtype=float)
        kern.normalise_q(self.x)
        self.P = self.p0.copy()

    def predict(self, f: Sequence[float], w: Sequence[float], dt: float,
                base_rate: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """Propagate over dt (s) with specific force f (m/s^2) and angular rate w (rad/s), body frame, in a
        base frame turning at base_rate (rad/s, base frame: the robot's own rotation, from core.fusion).
        A step of dt <= 0 does nothing (the fusion front end orders samples by time)."""
        if dt <= 0.0:
            return
        wb = self._no_turn if self.mode == "paper" else np.asarray(base_rate, dtype=float)
        self.P = self._predict(self.x, self.P, np.asarray(f, dtype=float), np.asarray(w, dtype=float), wb,
                               dt, self.gz, self.q_step * (dt / self.t_imu) if self._joseph else self.q_step)

    def update(self, p: Sequence[float], v: Sequence[float], q: Sequence[float]) -> float:
        """Fuse a linkage measurement (position, body velocity, attitude quaternion); returns the NIS
        (normalised innovation squared, chi-square with 10 dof for a consistent filter)."""
        z = self._z
        z[0:3] = p
        z[3:6] = v
        z[6:10] = q
        nis, self.P = kern.update(self.x, self.P, z, self.r_diag, self._joseph)
        return nis
