"""Core math benchmark: us per EKF predict, update, output computation, FK; against filterpy in-process.

Run: /work/venv/bin/python bench/bench_core.py [--n 20000]. Prints medians of per-call wall times
(time.perf_counter_ns: reading the clock is what a benchmark is for). The baseline is the same filter
(same model, F, Q, Joseph update, q renormalised) written with filterpy's ExtendedKalmanFilter and numpy.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core import description
from core.ekf import GRAVITY, HandEkf
from core.kinematics import Chain, fk, fk_jacobian
from core.outputs import OutputRules, Skeleton
from core.rotations import matrix_to_quat


def median_us(fn: Callable[[int], object], n: int) -> float:
    times = []
    for i in range(n):
        t0 = time.perf_counter_ns()
        fn(i)
        times.append(time.perf_counter_ns() - t0)
    return statistics.median(times) / 1000.0


def dcm(q: np.ndarray) -> np.ndarray:
    q0, q1, q2, q3 = q
    return np.array(
        [
            [1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)],
            [2 * (q1 * q2 + q0 * q3), 1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 - q0 * q1)],
            [2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), 1 - 2 * (q1 * q1 + q2 * q2)],
        ]
    )


def right_mul(p: np.ndarray) -> np.ndarray:
    p0, p1, p2, p3 = p
    return np.array([[p0, -p1, -p2, -p3], [p1, p0, p3, -p2], [p2, -p3, p0, p1], [p3, p2, -p1, p0]])


class FilterpyHandEkf:
    """The baseline: the hand EKF as a filterpy user would write it (numpy Jacobians, filterpy's algebra)."""

    def __init__(self, noise: description.EkfNoise, x0: np.ndarray) -> None:
        self.kf = ExtendedKalmanFilter(dim_x=10, dim_z=10)
        self.kf.x = x0.copy()
        self.kf.P = np.diag(np.repeat(noise.p0, (3, 3, 4)))
        self.q_step = np.diag(np.repeat(noise.q, (3, 3, 4)))
        self.R = np.diag(np.repeat(noise.r, (3, 3, 4)))
        self.g = np.array([0.0, 0.0, -GRAVITY])
        self.eye = np.eye(10)

    def predict(self, f: np.ndarray, w: np.ndarray, dt: float) -> None:
        x = self.kf.x
        p, v, q = x[:3], x[3:6], x[6:]
        R = dcm(q)
        s, u = q[0], q[1:]
        vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
        gx = np.array([[0, -self.g[2], self.g[1]], [self.g[2], 0, -self.g[0]], [-self.g[1], self.g[0], 0]])
        # d(R v)/dq and d(R^T g)/dq of the homogeneous quaternion form: equal to eq. 7's on the tangent space
        dRv = 2 * np.column_stack(
            [s * v + np.cross(u, v), (u @ v) * np.eye(3) + np.outer(u, v) - np.outer(v, u) - s * vx]
        )
        dRg = 2 * np.column_stack(
            [
                s * self.g - np.cross(u, self.g),
                (u @ self.g) * np.eye(3) + np.outer(u, self.g) - np.outer(self.g, u) + s * gx,
            ]
        )
        wx = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        angle = np.linalg.norm(w) * dt
        axis = w / np.linalg.norm(w) if angle > 0 else np.zeros(3)
        dq = np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])
        F = np.eye(10)
        F[0:3, 3:6] = R * dt
        F[0:3, 6:10] = dRv * dt
        F[3:6, 3:6] -= wx * dt
        F[3:6, 6:10] = dRg * dt
        F[6:10, 6:10] = right_mul(dq)
        qn = right_mul(dq) @ q
        qn /= np.linalg.norm(qn)
        F[:, 6:10] = F[:, 6:10] @ (np.eye(4) - np.outer(q, q))
        F[6:10, :] = (np.eye(4) - np.outer(qn, qn)) @ F[6:10, :]
        self.kf.F = F
        self.kf.Q = self.q_step
        xn = np.concatenate([p + R @ v * dt, v + (f + R.T @ self.g - np.cross(w, v)) * dt, qn])
        self.kf.predict_x = lambda u=0: setattr(self.kf, "x", xn)
        self.kf.predict()

    def update(self, z: np.ndarray) -> None:
        if z[6:] @ self.kf.x[6:] < 0:
            z = np.concatenate([z[:6], -z[6:]])
        self.kf.update(z, lambda x: self.eye, lambda x: x, R=self.R)
        self.kf.x[6:] /= np.linalg.norm(self.kf.x[6:])
        self.kf.P = 0.5 * (self.kf.P + self.kf.P.T)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=20000, help="calls per figure (>= 10^4)")
    n = ap.parse_args().n
    desc = description.load()
    rng = np.random.default_rng(3)
    chain = Chain.from_linkage(desc.linkage)
    q_joint = np.radians([21.5, 19.3, 62.1, 50.3, 61.4, 46.6, 39.2, -63.0])
    pose = fk(chain, q_joint)
    q0 = np.array(matrix_to_quat(pose.R))
    f = [tuple(v) for v in rng.normal(0, 0.3, (n, 3)) + np.array([0.0, 0.0, GRAVITY])]
    w = [tuple(v) for v in rng.normal(0, 0.2, (n, 3))]
    zp = [tuple(v) for v in np.array(pose.p) + rng.normal(0, 0.002, (n, 3))]
    zv = [tuple(v) for v in rng.normal(0, 0.05, (n, 3))]
    zq = [tuple(q0) for _ in range(n)]
    skel = Skeleton((-0.6, 0.3, 0.35), (-0.6, -0.06, 0.35), (-0.6, 0.12, 0.10))
    rules = OutputRules(desc.user, desc.outputs)
    rules.press_start()

    ekf = HandEkf(desc.ekf, desc.imu_rate_hz)
    ekf.initialise(pose.p, q0)
    ekf.predict(f[0], w[0], 0.01)  # load the compiled kernels before timing
    ekf.update(zp[0], zv[0], zq[0])
    t_pred = median_us(lambda i: ekf.predict(f[i], w[i], 0.01), n)
    t_upd = median_us(lambda i: ekf.update(zp[i], zv[i], zq[i]), n)
    hand = ekf.position
    t_out = median_us(lambda i: rules.compute(hand, skel), n)

    def cycle(i: int) -> None:
        ekf.predict(f[i], w[i], 0.01)
        ekf.update(zp[i], zv[i], zq[i])
        rules.compute(ekf.position, skel)

    t_cycle = median_us(cycle, n)

    base = FilterpyHandEkf(desc.ekf, np.concatenate([pose.p, np.zeros(3), q0]))
    fa, wa = np.array(f), np.array(w)
    za = np.column_stack([np.array(zp), np.array(zv), np.array(zq)])
    t_bpred = median_us(lambda i: base.predict(fa[i], wa[i], 0.01), n)
    t_bupd = median_us(lambda i: base.update(za[i]), n)

    def base_cycle(i: int) -> None:
        base.predict(fa[i], wa[i], 0.01)
        base.update(za[i])
        x = base.kf.x
        rules.compute((float(x[0]), float(x[1]), float(x[2])), skel)

    t_bcycle = median_us(base_cycle, n)

    # the two filters agree: same inputs from the same state
    ours = HandEkf(desc.ekf, desc.imu_rate_hz)
    ours.initialise(pose.p, q0)
    ref = FilterpyHandEkf(desc.ekf, ours.x.copy())
    for i in range(2000):
        ours.predict(f[i], w[i], 0.01)
        ref.predict(fa[i], wa[i], 0.01)
        ours.update(zp[i], zv[i], zq[i])
        ref.update(za[i])
    agree = float(np.abs(ours.x - ref.kf.x).max())
    agree_p = float(np.abs(ours.P - ref.kf.P).max())

    t_fk = median_us(lambda i: fk(chain, q_joint), n)
    t_fkj = median_us(lambda i: fk_jacobian(chain, q_joint), n)

    def row(name: str, ours: float, theirs: float | None = None, note: str = "") -> None:
        base = "" if theirs is None else f"   filterpy {theirs:8.2f}   ratio {theirs / ours:5.1f}x"
        print(f"  {name:<28}{ours:8.2f}{base}{note}")

    print(f"core math, median of {n} calls each (us); machine shared, expect +-30-80% between runs")
    row("EKF predict", t_pred, t_bpred)
    row("EKF update (10 meas.)", t_upd, t_bupd)
    row("outputs (eq. 13-21)", t_out)
    row("predict+update+outputs", t_cycle, t_bcycle, "   (target <= 50 us, >= 3x)")
    print(f"  sum of the medians          {t_pred + t_upd + t_out:8.2f}")
    print(f"  FK / FK + Jacobian          {t_fk:8.2f} / {t_fkj:.2f}")
    print(f"  agreement after 2000 cycles: |x - x_filterpy| {agree:.2e}, |P - P_filterpy| {agree_p:.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
