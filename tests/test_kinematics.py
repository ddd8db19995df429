"""FK, Jacobian, IK and attitude extraction against independent formulations and hand-computed poses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from core import description
from core.kinematics import Chain, Pose, fk, fk_batch, fk_jacobian, linkage_twist, solve_ik
from core.rotations import as_array, euler_zyx, euler_zyx_matrix, matrix_to_quat, quat_to_matrix

DESC = description.load()
CHAIN = Chain.from_linkage(DESC.linkage)
joints = arrays(np.float64, 8, elements=st.floats(-math.radians(150), math.radians(150)))


def dh_matrix(theta: float, alpha: float, a: float, d: float) -> np.ndarray:
    """Plain 4x4 standard DH matrix, Rz(theta) Tz(d) Tx(a) Rx(alpha), written out independently."""
    ct, st_, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [[ct, -st_ * ca, st_ * sa, a * ct], [st_, ct * ca, -ct * sa, a * st_], [0, sa, ca, d], [0, 0, 0, 1]]
    )


def chained(q: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    for j, th in zip(DESC.linkage.joints, q, strict=True):
        T = T @ dh_matrix(th, j.alpha, j.a, j.d)
    t = DESC.linkage.imu
    return T @ dh_matrix(t.theta, t.alpha, t.a, t.d)


def product_of_exponentials(q: np.ndarray) -> np.ndarray:
    """T(q) = exp([S_1] q_1) ... exp([S_8] q_8) M with screw axes from the chain at q = 0."""
    T = np.eye(4)
    frames = []
    for j in DESC.linkage.joints:
        frames.append(T.copy())
        T = T @ dh_matrix(0.0, j.alpha, j.a, j.d)
    t = DESC.linkage.imu
    home = T @ dh_matrix(t.theta, t.alpha, t.a, t.d)
    out = np.eye(4)
    for F, th in zip(frames, q, strict=True):
        w, o = F[:3, 2], F[:3, 3]
        v = -np.cross(w, o)
        S = np.zeros((4, 4))
        S[:3, :3] = [[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]
        S[:3, 3] = v
        out = out @ expm(S * th)
    return out @ home


def pose_matrix(p: Pose) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = as_array(p.R)
    T[:3, 3] = p.p
    return T


@given(joints)
@settings(max_examples=30, deadline=None)
def test_fk_is_a_rigid_transform_and_matches_independent_formulations(q: np.ndarray) -> None:
    T = pose_matrix(fk(CHAIN, q))
    R = T[:3, :3]
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    assert np.abs(T - chained(q)).max() < 1e-9
    assert np.abs(T - product_of_exponentials(q)).max() < 1e-9


@given(arrays(np.float64, (5, 8), elements=st.floats(-2.6, 2.6)))
@settings(max_examples=20, deadline=None)
def test_batched_fk_equals_single_fk(qs: np.ndarray) -> None:
    p, R = fk_batch(CHAIN, qs)
    for i, q in enumerate(qs):
        single = fk(CHAIN, q)
        assert np.allclose(p[i], single.p, atol=1e-12) and np.allclose(R[i], as_array(single.R), atol=1e-12)


@pytest.mark.parametrize(
    ("q_deg", "p", "R"),
    [
        # all zero: the links line up along base x, 50 + 200 + 200 + 200 + 10 mm; alphas sum to 0
        ((0,) * 8, (0.66, 0, 0), np.eye(3)),
        # joint 1 at 90 deg about the vertical base z: the whole arm along +y
        ((90, 0, 0, 0, 0, 0, 0, 0), (0, 0.66, 0), [[0, -1, 0], [1, 0, 0], [0, 0, 1]]),
        # joint 2 (also vertical, 50 mm out along x): the rest (610 mm) along +y
        ((0, 90, 0, 0, 0, 0, 0, 0), (0.05, 0.61, 0), [[0, -1, 0], [1, 0, 0], [0, 0, 1]]),
        # joint 3 turns about z_2 = -y (alpha_2 = 90 deg): +90 deg lifts the last 610 mm straight up
        ((0, 0, 90, 0, 0, 0, 0, 0), (0.05, 0, 0.61), [[0, 0, -1], [0, 1, 0], [1, 0, 0]]),
    ],
)
def test_golden_poses(q_deg: tuple[float, ...], p: tuple[float, ...], R: object) -> None:
    pose = fk(CHAIN, np.radians(q_deg))
    assert np.allclose(pose.p, p, atol=1e-12)
    assert np.allclose(as_array(pose.R), R, atol=1e-12)
    assert np.allclose(euler_zyx_matrix(*pose.attitude()), pose.R, atol=1e-12)


def test_golden_attitudes() -> None:
    assert np.allclose(fk(CHAIN, np.radians([90, 0, 0, 0, 0, 0, 0, 0])).attitude(), (0, 0, math.pi / 2))
    # joint 3 at +90 deg pitches the handle's x axis straight up: pitch -90 deg (gimbal lock, yaw 0)
    assert np.allclose(fk(CHAIN, np.radians([0, 0, 90, 0, 0, 0, 0, 0])).attitude()[1], -math.pi / 2)
    # joint 3 at +30 deg: pitch -30 deg
    assert np.allclose(fk(CHAIN, np.radians([0, 0, 30, 0, 0, 0, 0, 0])).attitude(), (0, -math.pi / 6, 0))


@given(joints)
@settings(max_examples=40, deadline=None)
def test_jacobian_matches_finite_differences(q: np.ndarray) -> None:
    pose, J = fk_jacobian(CHAIN, q)
    assert pose == fk(CHAIN, q)
    h = 1e-6
    for i in range(8):
        dq = np.zeros(8)
        dq[i] = h
        plus, minus = fk(CHAIN, q + dq), fk(CHAIN, q - dq)
        assert np.allclose((np.array(plus.p) - minus.p) / (2 * h), J[:3, i], atol=1e-7)
        w = Rotation.from_matrix(as_array(plus.R) @ as_array(minus.R).T).as_rotvec() / (2 * h)
        assert np.allclose(w, J[3:, i], atol=1e-7)


@given(joints, arrays(np.float64, 8, elements=st.floats(-2.0, 2.0)))
@settings(max_examples=40, deadline=None)
def test_linkage_twist_is_the_handles_motion_relative_to_the_base(q: np.ndarray, qdot: np.ndarray) -> None:
    """Central differences of FK along qdot: v (base frame) = R v_b, and w from R(t+h) R(t-h)^T."""
    pose, vb, w = linkage_twist(CHAIN, q, qdot)
    assert pose == fk(CHAIN, q)
    h = 1e-6
    plus, minus = fk(CHAIN, q + h * qdot), fk(CHAIN, q - h * qdot)
    assert np.allclose(as_array(pose.R) @ vb, (np.array(plus.p) - minus.p) / (2 * h), atol=1e-6)
    fd = Rotation.from_matrix(as_array(plus.R) @ as_array(minus.R).T).as_rotvec() / (2 * h)
    assert np.allclose(w, fd, atol=1e-6)


@given(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_euler_zyx_round_trip_away_from_gimbal_lock(roll: float, pitch: float, yaw: float) -> None:
    m = euler_zyx_matrix(roll, pitch, yaw)
    assert np.allclose(euler_zyx(m), (roll, pitch, yaw), atol=1e-9)
    # against scipy's intrinsic z-y'-x'' convention
    assert np.allclose(as_array(m), Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix(), atol=1e-12)


@given(arrays(np.float64, 4, elements=st.floats(-1, 1)).filter(lambda v: np.linalg.norm(v) > 0.1))
def test_quaternion_matrix_round_trip(v: np.ndarray) -> None:
    q = v / np.linalg.norm(v)
    back = matrix_to_quat(quat_to_matrix(q))
    assert np.allclose(back, q, atol=1e-9) or np.allclose(back, -q, atol=1e-9)
    # scipy uses [x, y, z, w] and active body -> world rotation matrices like ours
    assert np.allclose(
        as_array(quat_to_matrix(q)), Rotation.from_quat([*q[1:], q[0]]).as_matrix(), atol=1e-12
    )


@given(
    arrays(np.float64, 8, elements=st.floats(-2.0, 2.0)), arrays(np.float64, 8, elements=st.floats(-0.1, 0.1))
)
@settings(max_examples=30, deadline=None)
def test_ik_reaches_a_reachable_pose_within_the_limits(q: np.ndarray, offset: np.ndarray) -> None:
    # away from singular poses: near one (the smallest singular value of J below 0.02) damped least
    # squares from 0.1 rad away can stall a few um short (test_ik_near_a_singular_pose_says_so)
    assume(np.linalg.svd(fk_jacobian(CHAIN, q)[1], compute_uv=False)[-1] > 0.02)
    target = fk(CHAIN, q)
    r = solve_ik(CHAIN, target, q + offset, max_iter=300)
    assert r.converged, r
    assert np.all(r.q >= CHAIN.lower) and np.all(r.q <= CHAIN.upper)
    got = fk(CHAIN, r.q)
    assert np.allclose(got.p, target.p, atol=1e-9) and np.allclose(got.R, target.R, atol=1e-9)


def test_ik_near_a_singular_pose_says_so() -> None:
    # found by hypothesis: the linkage nearly straight (smallest singular value 0.008); the solver walks
    # towards the singularity and stalls about 2 um short. It must say so, with its true error.
    q = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -0.1015625, 0.078125, 0.0])
    target = fk(CHAIN, q)
    r = solve_ik(CHAIN, target, q + np.array([0.0625] * 3 + [0.0] + [0.0625] * 4), max_iter=300)
    got = fk(CHAIN, r.q)
    assert not r.converged and r.iterations == 300
    assert math.isclose(r.position_error, math.dist(target.p, got.p), rel_tol=1e-6)
    assert r.position_error < 1e-5
