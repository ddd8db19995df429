"""Eq. 22-23 with VFH+ (core/lead_vfh.py): in free space the user's turn is h_e (eq. 22 as the lead
controller reads it); near an obstacle it is bent into a free valley; no valley stops the robot; the
description's limits always hold."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from core import description
from core.controller import Gains, LeadController, turn_demand
from core.lead_vfh import VfhController
from core.navigation_config import NavigationConfig
from core.odometry import Pose2
from core.vfh import VfhPlus

DESC = description.load()
CONTROL = DESC.control
NAV = NavigationConfig.from_description(DESC)
GAINS = Gains(speed=1.0, turn=1.5)
ANGLES = np.radians(np.arange(-90.0, 90.0 + 1e-9, 0.25))
NO_ECHO = np.full(ANGLES.size, np.inf)
DT = 1.0 / CONTROL.rate_hz


def controller() -> VfhController:
    return VfhController(CONTROL, GAINS, VfhPlus(NAV.vfh))


def wall_ahead(distance: float) -> np.ndarray:
    """A wall across the robot's path `distance` m in front of the laser."""
    return np.where(np.abs(ANGLES) < 1.2, distance / np.cos(ANGLES), np.inf)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(-0.5, 0.5), st.floats(-1.2, 1.2), st.floats(0.0, 2.0)),
                min_size=1, max_size=40), st.floats(-math.pi, math.pi))
def test_in_free_space_h_e_is_the_users_turn(steps: list[tuple[float, float, float]], heading: float) -> None:
    nav, lead = controller(), LeadController(CONTROL, GAINS)
    pose = Pose2(3.0, -2.0, heading)
    for o_s, o_t, o_d in steps:
        cmd = nav.lead(o_s, o_t, o_d, "", pose, NO_ECHO, ANGLES)
        ref = lead.step(o_s, o_t, o_d, "")
        assert cmd.hold == "" and cmd.steering.reason == "target"
        assert math.isclose(cmd.h_e, turn_demand(o_t), abs_tol=1e-9)  # eq. 22 in free space
        assert math.isclose(cmd.omega, ref.omega, abs_tol=1e-12)  # the lead controller's yaw rate
        assert cmd.v <= ref.v + 1e-12  # no faster: v is cut to its part along h_e
        assert math.isclose(cmd.p_e, ref.p_e)
        lead.v = cmd.v  # both ramp from the same speed


def test_an_obstacle_bends_the_users_straight_on_into_a_free_valley() -> None:
    nav = controller()
    pose = Pose2(0.0, 0.0, 0.0)
    post = np.where(np.abs(ANGLES) < math.atan2(0.15, 1.0), 1.0, np.inf)  # a 0.3 m post 1 m ahead
    for _ in range(10):
        cmd = nav.lead(0.5, 0.0, CONTROL.desired_distance, "", pose, post, ANGLES)
    assert cmd.hold == "" and abs(cmd.h_e) > math.radians(20)  # O_T' = 0, yet it turns off the post
    k = round(cmd.steering.sector) % NAV.vfh.n_sectors
    assert not nav.vfh.binary[k] and nav.vfh.binary[0]  # out of the blocked sector straight ahead


def test_no_valley_holds_and_stops_within_the_limits() -> None:
    nav = controller()
    pose = Pose2(0.0, 0.0, 0.0)
    for _ in range(100):
        cmd = nav.lead(0.5, 0.0, 0.0, "", pose, NO_ECHO, ANGLES)  # speed up in free space
    assert cmd.v > 0.5
    ring = np.full(ANGLES.size, 0.45)  # boxed in: everything within r_r+s
    cycles, v = 0, cmd.v
    while True:
        cmd = nav.lead(0.5, 0.0, 0.0, "", pose, ring, ANGLES)
        if cmd.hold:
            assert cmd.hold == "blocked"
            assert v - cmd.v <= CONTROL.max_accel * DT + 1e-12
        v = cmd.v
        cycles += 1
        if v == 0.0 and cmd.omega == 0.0:
            break
        assert cycles < 200
    assert nav.vfh.masked.all()


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(-1, 1), st.floats(-2, 2), st.floats(0, 3), st.floats(0.3, 5),
                          st.sampled_from(["", "", "grip_lost"])), min_size=1, max_size=60))
def test_limits_always_hold(steps: list[tuple[float, float, float, float, str]]) -> None:
    nav = controller()
    pose, v, w = Pose2(0.0, 0.0, 0.0), 0.0, 0.0
    for o_s, o_t, o_d, wall, hold in steps:
        cmd = nav.lead(o_s, o_t, o_d, hold, pose, wall_ahead(wall), ANGLES)
        assert 0.0 <= cmd.v <= CONTROL.max_speed and abs(cmd.omega) <= CONTROL.max_turn_rate + 1e-12
        assert abs(cmd.v - v) <= CONTROL.max_accel * DT + 1e-12
        assert abs(cmd.omega - w) <= CONTROL.max_turn_accel * DT + 1e-12
        if not cmd.hold and cmd.v > max(math.cos(cmd.h_e), 0.0) * CONTROL.max_speed:
            assert cmd.v < v  # above its part along h_e: slowing down
        v, w = cmd.v, cmd.omega
