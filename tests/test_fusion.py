"""The fusion front end: timestamp order, late and duplicate samples, degraded modes when a stream stops."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from core import description
from core.ekf import GRAVITY
from core.fusion import BaseRate, HandFusion
from core.kinematics import Chain, fk, fk_jacobian
from core.rotations import as_array, matrix_to_quat, quat_log, quat_mul

DESC = description.load()
CHAIN = Chain.from_linkage(DESC.linkage)
Q0 = np.radians([21.5, 19.3, 62.1, 50.3, 61.4, 46.6, 39.2, -63.0])
RATE = np.array([0.3, -0.2, 0.25, 0.1, -0.3, 0.2, 0.15, -0.1])  # rad/s on every joint


def joints(t: float) -> np.ndarray:
    return Q0 + RATE * t


def samples(duration: float) -> list[tuple[str, float, tuple[np.ndarray, ...]]]:
    """Encoder samples at 250 Hz and IMU samples at 100 Hz (standing still: f = -R^T g, w = 0)."""
    out: list[tuple[str, float, tuple[np.ndarray, ...]]] = []
    for k in range(int(duration * 250)):
        t = k / 250
        out.append(("enc", t, (joints(t),)))
    for k in range(int(duration * 100)):
        t = 0.002 + k / 100
        R = as_array(fk(CHAIN, joints(t)).R)
        out.append(("imu", t, (R.T @ [0, 0, GRAVITY], np.zeros(3))))
    return sorted(out, key=lambda s: s[1])


def feed(fusion: HandFusion, seq: list[tuple[str, float, tuple[np.ndarray, ...]]]) -> None:
    for kind, t, data in seq:
        if kind == "enc":
            fusion.add_joints(t, data[0])
        elif kind == "odo":
            fusion.add_base_rate(t, float(data[0][0]))
        else:
            fusion.add_imu(t, data[0], data[1])


@given(st.randoms(use_true_random=False))
@settings(max_examples=10, deadline=None)
def test_reordering_within_the_window_changes_nothing(rnd: object) -> None:
    seq = samples(0.6)
    shuffled = list(seq)
    # swap neighbours less than the reorder window (20 ms) apart: transport jitter
    for i in range(0, len(shuffled) - 1, 2):
        if rnd.random() < 0.5 and shuffled[i + 1][1] - shuffled[i][1] < 0.015:  # type: ignore[attr-defined]
            shuffled[i], shuffled[i + 1] = shuffled[i + 1], shuffled[i]
    a, b = HandFusion(DESC), HandFusion(DESC)
    feed(a, seq)
    feed(b, shuffled)
    a.flush()
    b.flush()
    assert np.array_equal(a.ekf.x, b.ekf.x) and np.array_equal(a.ekf.P, b.ekf.P)
    assert b.health.late == 0 and b.health.duplicates == 0


def test_late_and_duplicate_samples_are_dropped_and_counted() -> None:
    f = HandFusion(DESC)
    seq = samples(0.4)
    feed(f, seq)
    x = f.ekf.x.copy()
    f.add_joints(0.1, joints(0.1))  # long processed: late
    f.add_imu(seq[-1][1], np.zeros(3), np.zeros(3)) if seq[-1][0] == "imu" else f.add_joints(
        seq[-1][1], joints(seq[-1][1])
    )
    f.add_imu(math.nan, np.zeros(3), np.zeros(3))
    assert f.health.late == 2 and f.health.duplicates == 1
    assert np.array_equal(f.ekf.x, x)


def test_tracks_the_linkage_and_reports_fused() -> None:
    f = HandFusion(DESC)
    feed(f, samples(2.0))
    est = f.estimate()
    assert est is not None and est.mode == "fused"
    assert np.linalg.norm(np.array(est.position) - fk(CHAIN, joints(est.t)).p) < 0.01


def test_missing_imu_degrades_to_update_only() -> None:
    f = HandFusion(DESC)
    feed(f, [s for s in samples(2.0) if s[0] == "enc" or s[1] < 0.5])
    est = f.estimate()
    assert est is not None and est.mode == "update_only"
    assert np.linalg.norm(np.array(est.position) - fk(CHAIN, joints(est.t)).p) < 0.01


def test_missing_linkage_coasts_then_gives_no_estimate() -> None:
    seq = samples(2.0)

    def run(keep: object) -> HandFusion:
        f = HandFusion(DESC)
        feed(f, [s for s in seq if keep(s)])  # type: ignore[operator]
        return f

    coasting = run(lambda s: s[1] < 1.0 or (s[0] == "imu" and s[1] < 1.1))  # 0.1 s < max_coast
    est = coasting.estimate()
    assert est is not None and est.mode == "prediction_only"
    lost = run(lambda s: s[1] < 1.0 or s[0] == "imu")  # 1 s without the linkage
    assert lost.estimate() is None and lost.health.mode == "prediction_only"
    back = run(lambda s: not (1.0 <= s[1] < 1.5 and s[0] == "enc"))  # the linkage comes back
    est = back.estimate()
    assert est is not None and est.mode == "fused"
    assert np.linalg.norm(np.array(est.position) - fk(CHAIN, joints(est.t)).p) < 0.01


def test_non_finite_samples_are_dropped_and_counted() -> None:
    f = HandFusion(DESC)
    seq = samples(0.5)
    feed(f, seq)
    f.add_imu(0.6, (math.nan, 0.0, 9.8), (0.0, 0.0, 0.0))
    f.add_joints(0.6, [math.inf, *joints(0.6)[1:]])
    f.flush()
    assert f.health.malformed == 2 and np.all(np.isfinite(f.ekf.x))


def test_an_imu_gap_is_not_integrated_over() -> None:
    """No IMU from 0.9 s and no linkage from 1.0 s; at 1.1 s the IMU returns with one strong sample. It must
    not be applied over the 0.1 s since the filter's time (imu_timeout=10 s shows what that would do).
    Checked when the linkage is back, at 1.19 s."""
    seq = [s for s in samples(1.2) if not (0.9 <= s[1] < 1.1 and s[0] == "imu") and not 1.0 <= s[1] < 1.19]
    first = next(i for i, s in enumerate(seq) if s[0] == "imu" and s[1] >= 1.1)
    seq[first] = ("imu", seq[first][1], (seq[first][2][0] + 50.0, seq[first][2][1]))

    def error(fusion: HandFusion) -> float:
        feed(fusion, seq)
        fusion.flush()
        return float(np.linalg.norm(fusion.ekf.x[:3] - fk(CHAIN, joints(seq[-1][1])).p))

    assert error(HandFusion(DESC)) < 0.01
    assert error(HandFusion(DESC, imu_timeout=10.0)) > 0.05


def test_the_robots_own_turn_is_taken_out_of_the_gyro() -> None:
    """The robot turns at 0.5 rad/s with the hand held still on the linkage: the gyro sees the turn, the
    linkage does not. From the gyro minus the linkage's rate (the default) or from the odometry's yaw rate
    (50 Hz) the estimate stays on the linkage's; with the base taken as inertial, or once the odometry
    stops (older than base_timeout: a base at rest), it turns with the robot."""
    pose = fk(CHAIN, Q0)
    R, p = as_array(pose.R), np.array(pose.p)
    wb = np.array([0.0, 0.0, 0.5])
    imu = (R.T @ (np.cross(wb, np.cross(wb, p)) + np.array([0.0, 0.0, GRAVITY])), R.T @ wb)
    seq = [("enc", k / 250, (Q0,)) for k in range(500)] + [("imu", 0.002 + k / 100, imu) for k in range(200)]

    def attitude_error(until: float, base_rate: BaseRate) -> float:
        odometry = [("odo", k / 50, (wb[2:],)) for k in range(100) if k / 50 < until]
        f = HandFusion(DESC, base_rate=base_rate)
        feed(f, sorted(seq + odometry, key=lambda s: s[1]))
        f.flush()
        q, qt = f.ekf.quaternion, matrix_to_quat(pose.R)
        assert f.health.base_samples == len(odometry)
        return float(np.linalg.norm(quat_log(quat_mul((qt[0], -qt[1], -qt[2], -qt[3]), q))))

    assert attitude_error(math.inf, "odometry") < 1e-3
    assert attitude_error(0.0, "linkage") < 1e-3
    assert attitude_error(math.inf, "none") > 0.1  # the paper's inertial base
    assert attitude_error(0.0, "odometry") > 0.1
    assert attitude_error(1.0, "odometry") > 0.05  # odometry lost at 1 s


@given(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(0.0, 0.5))
@settings(max_examples=20, deadline=None)
def test_the_gyro_minus_the_linkage_is_the_bases_rate(wx: float, wy: float, wz: float, hand: float) -> None:
    """Base turning at a constant (wx, wy, wz) rad/s while joint 1 swings at `hand` rad/s: the gyro (ideal)
    measures R^T (w_B + J_w qdot); the fusion's base rate, from the quantisation-free linkage, is w_B."""
    wb = np.array([wx, wy, wz])
    rate = np.zeros(8)
    rate[0] = hand
    f = HandFusion(DESC)
    for k in range(30):
        t = k / 250
        q = Q0 + rate * t
        pose, jac = fk_jacobian(CHAIN, q)
        R = as_array(pose.R)
        f.add_imu(t, R.T @ [0.0, 0.0, GRAVITY], R.T @ (wb + jac[3:] @ rate))
        f.add_joints(t, q)
    f.flush()
    assert np.allclose(f.base_omega, wb, atol=1e-9)
