"""The hand EKF: Jacobians against finite differences, invariants under arbitrary inputs, dead reckoning and
convergence against an independent physical trajectory, and chi-square (NEES) consistency."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from core import description
from core import ekf_kernels as kern
from core.description import EkfNoise
from core.ekf import GRAVITY, HandEkf
from core.rotations import quat_exp, quat_log, quat_mul, quat_to_matrix

DESC = description.load()
vec3 = arrays(np.float64, 3, elements=st.floats(-5, 5))
unit_q = (
    arrays(np.float64, 4, elements=st.floats(-1, 1))
    .filter(lambda v: np.linalg.norm(v) > 0.2)
    .map(lambda v: v / np.linalg.norm(v))
)


def continuous_f(x: np.ndarray, f: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Eq. 4-6 written out with numpy (q not normalised: the paper's A differentiates eq. 7 as written)."""
    R = np.array(quat_to_matrix(x[6:])).reshape(3, 3)
    v = x[3:6]
    qdot = 0.5 * np.array(quat_mul(x[6:], (0.0, *w)))
    return np.concatenate([R @ v, f + R.T @ [0, 0, -GRAVITY] - np.cross(w, v), qdot])


def numeric_jacobian(fun, x: np.ndarray, h: float = 1e-6) -> np.ndarray:  # type: ignore[no-untyped-def]
    cols = []
    for i in range(len(x)):
        d = np.zeros(len(x))
        d[i] = h
        cols.append((fun(x + d) - fun(x - d)) / (2 * h))
    return np.array(cols).T


@given(vec3, vec3, unit_q, vec3, vec3, vec3, st.floats(1e-3, 0.05))
@settings(max_examples=60, deadline=None)
def test_transition_matrix_is_the_jacobian_of_the_discrete_step(
    p: np.ndarray, v: np.ndarray, q: np.ndarray, f: np.ndarray, w: np.ndarray, wb: np.ndarray, dt: float
) -> None:
    """Also in a turning base frame (wb: the base's own rate)."""
    x = np.concatenate([p, v, q])

    def stepped(xx: np.ndarray) -> np.ndarray:
        y = xx.copy()
        y[6:] /= np.linalg.norm(y[6:])  # the state's q is a unit quaternion: only its direction counts
        kern.step(y, f, w, wb, dt, -GRAVITY)
        return y

    F = kern.step(x.copy(), f, w, wb, dt, -GRAVITY)
    assert np.allclose(numeric_jacobian(stepped, x), F, atol=1e-6)


@given(vec3, vec3, unit_q, vec3, vec3)
@settings(max_examples=40, deadline=None)
def test_paper_mode_is_the_literal_procedure(
    p: np.ndarray, v: np.ndarray, q: np.ndarray, f: np.ndarray, w: np.ndarray
) -> None:
    x = np.concatenate([p, v, q])
    A = numeric_jacobian(lambda xx: continuous_f(xx, f, w), x)
    k = HandEkf(DESC.ekf, DESC.imu_rate_hz, mode="paper")
    P0 = np.diag(np.linspace(0.5, 2.0, 10))
    k.x, k.P = x.copy(), P0.copy()
    k.predict(f, w, 0.01)
    expect = x + A @ x * 0.01  # step (2)-(3)
    expect[6:] /= np.linalg.norm(expect[6:])  # step (4)
    assert np.allclose(k.x, expect, atol=1e-7)
    assert np.allclose(k.P, A @ P0 @ A.T + np.diag(k.q_step), atol=1e-6)  # step (5): no dt


def ekf_with(
    p0: float = 1.0, q: tuple[float, float, float] = DESC.ekf.q, r: tuple[float, float, float] = DESC.ekf.r
) -> HandEkf:
    return HandEkf(EkfNoise((p0, p0, p0), q, r), 100.0)


ops = st.lists(
    st.one_of(
        st.tuples(st.just("predict"), vec3.map(lambda a: a * 4), vec3, st.floats(0.0, 0.05)),
        st.tuples(
            st.just("update"), vec3.map(lambda a: a / 5), vec3, unit_q.map(lambda q: q * np.sign(q[1] + 0.1))
        ),
    ),
    min_size=1,
    max_size=60,
)


@given(ops)
@settings(max_examples=60, deadline=None)
def test_covariance_stays_symmetric_psd_and_q_unit(
    seq: list[tuple[str, np.ndarray, np.ndarray, object]],
) -> None:
    k = HandEkf(DESC.ekf, DESC.imu_rate_hz)
    k.initialise((0.1, -0.2, 0.3), (1.0, 0.0, 0.0, 0.0))
    for op, a, b, c in seq:
        if op == "predict":
            k.predict(a, b, float(c))  # type: ignore[arg-type]
        else:
            assert k.update(a, b, c) >= 0.0  # type: ignore[arg-type]
        assert np.array_equal(k.P, k.P.T)
        assert np.linalg.eigvalsh(k.P).min() > -1e-12 * max(1.0, np.abs(k.P).max())
        assert abs(np.linalg.norm(k.x[6:]) - 1.0) < 1e-12
        assert np.all(np.isfinite(k.x))


class Trajectory:
    """An independent physical truth: smooth position and attitude, IMU from their derivatives."""

    def p(self, t: float) -> np.ndarray:
        return np.array([0.1 * math.sin(1.3 * t), 0.05 * math.cos(0.7 * t), 0.08 * math.sin(2.0 * t)])

    def rot(self, t: float) -> Rotation:
        return Rotation.from_rotvec([0.3 * math.sin(0.5 * t), 0.2 * math.cos(0.8 * t), 0.4 * t])

    def q(self, t: float) -> np.ndarray:
        x, y, z, w = self.rot(t).as_quat()
        return np.array([w, x, y, z])

    def v_body(self, t: float, h: float = 1e-5) -> np.ndarray:
        return self.rot(t).inv().apply((self.p(t + h) - self.p(t - h)) / (2 * h))

    def imu(self, t: float, h: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
        acc = (self.p(t + h) - 2 * self.p(t) + self.p(t - h)) / (h * h)
        f = self.rot(t).inv().apply(acc + np.array([0, 0, GRAVITY]))
        w = (self.rot(t - h).inv() * self.rot(t + h)).as_rotvec() / (2 * h)
        return f, w


def test_dead_reckoning_follows_a_physical_trajectory() -> None:
    """Noise-free IMU, no updates: catches any sign error in eq. 4-6 (gravity, w x v, q_dot, DCM)."""
    tr = Trajectory()
    k = HandEkf(DESC.ekf, 1000.0)
    k.initialise(tr.p(0.0), tr.q(0.0), tr.v_body(0.0))
    dt = 0.001
    for i in range(1, 1001):
        t = i * dt
        f, w = tr.imu(t - dt / 2)  # midpoint sample
        k.predict(f, w, dt)
    # first-order (Euler) error is ~0.5 mm here; a sign error in any term would be metres
    assert np.linalg.norm(k.x[:3] - tr.p(1.0)) < 2e-3
    assert np.linalg.norm(k.x[3:6] - tr.v_body(1.0)) < 5e-3
    assert min(np.linalg.norm(k.x[6:] - tr.q(1.0)), np.linalg.norm(k.x[6:] + tr.q(1.0))) < 1e-4


@pytest.mark.parametrize(
    "noise",
    [DESC.ekf, EkfNoise((1.0, 1.0, 1.0), (0.0, 1e-4, 1e-7), (1e-4, 1e-3, 1e-4))],
    ids=["description-defaults", "tight"],
)
def test_converges_on_noise_free_data_from_a_wrong_start(noise: EkfNoise) -> None:
    tr = Trajectory()
    k = HandEkf(noise, 100.0)
    wrong_q = quat_mul(tr.q(0.0), quat_exp((0.1, -0.1, 0.12)))
    k.initialise(
        tr.p(0.0) + np.array([0.05, -0.04, 0.03]), wrong_q, tr.v_body(0.0) + np.array([0.2, 0.1, -0.1])
    )
    dt = 0.01
    for i in range(1, 3001):
        t = i * dt
        f, w = tr.imu(t - dt / 2)
        k.predict(f, w, dt)
        k.update(tr.p(t), tr.v_body(t), -tr.q(t) if i % 2 else tr.q(t))  # both signs of q
    assert np.linalg.norm(k.x[:3] - tr.p(30.0)) < 2e-3
    assert np.linalg.norm(k.x[3:6] - tr.v_body(30.0)) < 5e-3
    assert min(np.linalg.norm(k.x[6:] - tr.q(30.0)), np.linalg.norm(k.x[6:] + tr.q(30.0))) < 1e-3


def xi(q: np.ndarray) -> np.ndarray:
    """4x3: q (x) (0, d/2) = 1/2 Xi(q) d."""
    w, x, y, z = q
    return np.array([[-x, -y, -z], [w, -z, y], [z, w, -x], [-y, x, w]])


def mean_nees(r_filter_scale: float, runs: int = 25, steps: int = 200) -> float:
    """Truth from the discrete model with exact inputs; the filter gets noisy inputs and measurements whose
    covariances match its Q and R (radial quaternion noise aside)."""
    rng = np.random.default_rng(7)
    dt, sf, sw = 0.01, 0.5, 0.05
    r = (1e-4, 1e-3, 1e-4)
    q = (0.0, (sf * dt) ** 2, (sw * dt / 2) ** 2)
    total, n = 0.0, 0
    for _ in range(runs):
        x = np.array(
            [0.1, 0.2, -0.1, 0.0, 0.0, 0.0, *Rotation.random(random_state=rng).as_quat()[[3, 0, 1, 2]]]
        )

        def measure(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            dq = quat_exp(rng.normal(0, 2 * math.sqrt(r[2]), 3))
            return (
                x[:3] + rng.normal(0, math.sqrt(r[0]), 3),
                x[3:6] + rng.normal(0, math.sqrt(r[1]), 3),
                np.array(quat_mul(x[6:], dq)) * rng.choice([-1, 1]),
            )

        k = HandEkf(EkfNoise((1, 1, 1), q, tuple(v * r_filter_scale for v in r)), 1 / dt)  # type: ignore[arg-type]
        zp, zv, zq = measure(x)
        k.initialise(zp, zq, zv)
        k.P = np.diag(np.repeat(r, (3, 3, 4)) * r_filter_scale)
        for i in range(steps):
            # specific force that cancels gravity plus random acceleration keeps |v| at hand speeds: the
            # diagonal Q ignores gyro noise entering through w x v, which matters only at many m/s
            R = np.array(quat_to_matrix(x[6:])).reshape(3, 3)
            f, w = R.T @ [0, 0, GRAVITY] + rng.normal(0, 2, 3), rng.normal(0, 1, 3)
            kern.step(x, f, w, np.zeros(3), dt, -GRAVITY)
            k.predict(f + rng.normal(0, sf, 3), w + rng.normal(0, sw, 3), dt)
            k.update(*measure(x))
            if i < 20:
                continue
            qe = k.x[6:] if k.x[6:] @ x[6:] >= 0 else -k.x[6:]
            T = np.zeros((9, 10))
            T[:6, :6] = np.eye(6)
            T[6:, 6:] = 2 * xi(qe).T
            e = np.concatenate([x[:6] - k.x[:6], 2 * xi(qe).T @ (x[6:] - qe)])
            total += float(e @ np.linalg.solve(T @ k.P @ T.T, e))
            n += 1
    return total / n


def test_nees_is_chi_square_consistent_and_the_check_has_power() -> None:
    runs, dof = 25, 9
    lo, hi = chi2.ppf(0.005, dof * runs) / runs, chi2.ppf(0.995, dof * runs) / runs
    assert lo < mean_nees(1.0, runs) < hi
    assert not lo < mean_nees(10.0, runs) < hi  # a filter with R ten times too large fails it


def attitude_error(q: np.ndarray, truth: np.ndarray) -> float:
    return float(np.linalg.norm(quat_log(quat_mul((truth[0], -truth[1], -truth[2], -truth[3]), q))))


@given(arrays(np.float64, 3, elements=st.floats(-0.6, 0.6)), unit_q, st.floats(0.1, 1.0),
       st.sampled_from([-1.0, 1.0]), st.floats(0.004, 0.02))
@settings(max_examples=40, deadline=None)
def test_base_rate_makes_a_rigid_turn_of_base_and_hand_exact(
    p: np.ndarray, q: np.ndarray, rate: float, sign: float, dt: float
) -> None:
    """The base turns about its vertical axis at a constant rate with the hand held still on it: the gyro
    reads R^T wb, the accelerometer the centripetal acceleration less gravity. Propagated for 1 s without
    any linkage update, the filter given the base's rate stays where the hand is; the paper mode (which
    ignores it) and the discrete mode without it turn the hand with the robot."""
    wb = np.array([0.0, 0.0, sign * rate])
    R = np.array(quat_to_matrix(q)).reshape(3, 3)
    w = R.T @ wb
    f = R.T @ (np.cross(wb, np.cross(wb, p)) + np.array([0.0, 0.0, GRAVITY]))
    filters = {"base": HandEkf(DESC.ekf, DESC.imu_rate_hz), "none": HandEkf(DESC.ekf, DESC.imu_rate_hz),
               "paper": HandEkf(DESC.ekf, DESC.imu_rate_hz, mode="paper")}
    for k in filters.values():
        k.initialise(p, q)
    for _ in range(round(1.0 / dt)):
        filters["base"].predict(f, w, dt, wb)
        filters["none"].predict(f, w, dt)
        filters["paper"].predict(f, w, dt, wb)
    turned = rate * round(1.0 / dt) * dt
    exact = filters["base"]
    assert np.linalg.norm(exact.x[:3] - p) < 1e-9 and np.linalg.norm(exact.x[3:6]) < 1e-9
    assert attitude_error(exact.x[6:], q) < 1e-9
    assert abs(attitude_error(filters["none"].x[6:], q) - turned) < 1e-6  # the robot's whole turn
    assert attitude_error(filters["paper"].x[6:], q) > 0.5 * turned
