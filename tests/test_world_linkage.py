"""The linkage multibody generated from the description has the DH chain's forward kinematics; its
joints are limited; released, it falls."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from world_helpers import DESC, LET_GO, world

from pybullet_world import linkage
from pybullet_world.policy import ScriptedPolicy, Segment, UserCommand
from pybullet_world.world import World


def dh(theta: float, alpha: float, a: float, d: float) -> np.ndarray:
    """Standard DH, written out independently of the world: Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st_, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st_ * ca, st_ * sa, a * ct],
                     [st_, ct * ca, -ct * sa, a * st_],
                     [0.0, sa, ca, d],
                     [0.0, 0.0, 0.0, 1.0]])


def chain(theta: list[float]) -> np.ndarray:
    """Eq. 1: T = T_1^B ... T_8^7 T_s^8."""
    t = np.eye(4)
    for j, q in zip(DESC.linkage.joints, theta, strict=True):
        t = t @ dh(q, j.alpha, j.a, j.d)
    s = DESC.linkage.imu
    return t @ dh(s.theta, s.alpha, s.a, s.d)


@pytest.fixture(scope="module")
def still() -> Iterator[World]:
    w = world(LET_GO)
    yield w
    w.close()


angles = st.lists(st.floats(-2.6, 2.6), min_size=8, max_size=8)


@settings(max_examples=60, deadline=None)
@given(angles)
def test_multibody_forward_kinematics_is_the_dh_chain(still: World, theta: list[float]) -> None:
    linkage.reset(still.client, still.robot.lead, theta)
    base_pos, base_rot = still.base_frame()
    imu_pos, imu_rot = still.robot.link_frame(still.robot.lead.imu)
    expected = chain(theta)
    assert np.allclose(base_rot.T @ (imu_pos - base_pos), expected[:3, 3], atol=1e-6)
    assert np.allclose(base_rot.T @ imu_rot, expected[:3, :3], atol=1e-6)
    truth = still.joints()
    assert np.allclose(truth.theta, theta, atol=1e-9)
    assert [j.theta_from_raw(r) for j, r in zip(DESC.linkage.joints, truth.raw, strict=True)] == \
        pytest.approx(theta, abs=1e-9)


def test_linkage_base_is_at_the_mount() -> None:
    with world(LET_GO) as w:
        base_pos, base_rot = w.base_frame()
        pos, rot = w.robot.pose()
        assert np.allclose(rot.T @ (base_pos - pos), DESC.linkage.mount, atol=1e-6)
        assert np.allclose(rot.T @ base_rot, np.eye(3), atol=1e-6)


def test_the_start_puts_the_handle_in_the_hand() -> None:
    with world() as w:
        assert w.handle_error() < 0.005
        w.step(240)
        assert w.handle_error() < 0.005
        assert w.grip.held


def test_dropped_grip_lets_the_linkage_fall_within_its_limits() -> None:
    drop = ScriptedPolicy([Segment(0.0, UserCommand()), Segment(0.5, UserCommand(grip=False))])
    with world(drop) as w:
        w.step(120)
        held_z = w.imu().position[2]
        assert w.grip.held
        w.step(480)
        assert not w.grip.held
        assert w.imu().position[2] < held_z - 0.2
        assert w.handle_error() > 0.2
        theta = w.joints().theta
        for j, q in zip(DESC.linkage.joints, theta, strict=True):
            assert j.lower - 0.02 <= q <= j.upper + 0.02


def test_joint_friction_holds_a_slow_linkage_and_gravity_wins_over_it() -> None:
    """Friction is the encoder bearings' small torque: it cannot hold the dropped linkage up."""
    with world(LET_GO) as w:
        z0 = w.imu().position[2]
        w.step(240)
        assert w.imu().position[2] < z0 - 0.1
