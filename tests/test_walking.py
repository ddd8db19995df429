"""The user's walking model (pybullet_world.walking): their own pace, the band, the limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pybullet_world.walking import Walk, step

DT = 1.0 / 240.0
WALK = Walk()
coord = st.floats(-3.0, 3.0)
speed = st.floats(0.0, 1.0)


@settings(max_examples=200, deadline=None)
@given(ux=coord, uy=coord, vx=st.floats(-1.0, 1.0), vy=st.floats(-1.0, 1.0), heading=st.floats(-4.0, 4.0),
       pace=speed, waited=st.floats(0.0, 5.0), lead_v=speed, lead_w=st.floats(-1.0, 1.0),
       steps=st.integers(1, 400))
def test_never_nearer_than_the_minimum_and_within_the_speed_and_accel_limits(
        ux: float, uy: float, vx: float, vy: float, heading: float, pace: float, waited: float,
        lead_v: float, lead_w: float, steps: int) -> None:
    base = np.array([0.0, 0.0])
    position = np.array([ux, uy])
    if np.hypot(ux, uy) < WALK.minimum:
        position = np.array([WALK.minimum + 0.01, 0.0])
    velocity = np.array([vx, vy]) * min(1.0, WALK.max_speed / max(1e-9, math.hypot(vx, vy)))
    for _ in range(steps):
        before = velocity
        position, velocity = step(WALK, position, velocity, base, heading, pace, DT, waited)
        assert float(np.hypot(*(position - base))) >= WALK.minimum - 1e-9
        assert float(np.hypot(*velocity)) <= WALK.max_speed + 1e-9
        assert float(np.hypot(*(velocity - before))) <= WALK.max_accel * DT + 1e-9
        # the robot drives on at (lead_v, lead_w), its lead base with it
        heading += lead_w * DT
        base = base + lead_v * DT * np.array([math.cos(heading), math.sin(heading)])


@given(d=st.floats(0.0, 3.0), pace=speed, waited=st.floats(0.0, 10.0))
def test_the_intended_speed_is_the_pace_in_the_band_held_back_near_pulled_far(
        d: float, pace: float, waited: float) -> None:
    s = WALK.speed_along(d, pace, waited)
    assert s <= WALK.max_speed
    if waited < WALK.patience:
        assert s >= 0.0
        if WALK.near <= d <= WALK.far:
            assert s == pytest.approx(pace)
        if d <= WALK.stop:
            assert s == 0.0
        if d > WALK.far:
            assert s >= min(WALK.max_speed, pace + (d - WALK.far) / WALK.pull_time) - 1e-12
        if d < WALK.near:
            assert s <= pace
    elif d < WALK.near:
        assert -WALK.back_speed <= s < 0.0  # kept waiting, the user gives the robot room


def _follow(pace: float, lead_speed: float, seconds: float, d0: float = 0.8) -> float:
    """Distance after `seconds` behind a lead base driving straight on at `lead_speed`."""
    position, velocity, base = np.array([-d0, 0.0]), np.zeros(2), np.zeros(2)
    waited = 0.0
    for _ in range(round(seconds / DT)):
        waited = waited + DT if lead_speed < 0.02 else 0.0  # as the Person counts it
        position, velocity = step(WALK, position, velocity, base, 0.0, pace, DT, waited)
        base = base + np.array([lead_speed * DT, 0.0])
    return float(base[0] - position[0])


def test_the_user_walks_at_their_own_pace_so_the_distance_is_not_fixed_by_the_world() -> None:
    # a robot a little faster than the user draws away inside the band, slower: they catch up with it
    assert _follow(0.5, 0.6, 1.0, d0=0.71) > 0.71 + 0.05
    assert WALK.stop < _follow(0.5, 0.4, 3.0, d0=0.8) < WALK.near
    # a robot that runs away pulls them along on the soft spring: a gap beyond the band, seconds long
    gap = _follow(0.3, 0.6, 30.0)
    assert gap == pytest.approx(WALK.far + (0.6 - 0.3) * WALK.pull_time, abs=0.02)
    # a robot that stands: the user stops at `stop`, and kept waiting steps back to `near`
    assert _follow(0.3, 0.0, WALK.patience - 0.2, d0=WALK.near + 0.2) == pytest.approx(WALK.stop, abs=0.03)
    assert _follow(0.3, 0.0, 10.0, d0=WALK.near + 0.2) == pytest.approx(WALK.near, abs=0.01)


def test_at_a_turn_the_user_lags_and_then_steps_back_behind_the_robot() -> None:
    position, velocity, base = np.array([-0.8, 0.0]), np.zeros(2), np.zeros(2)
    heading = math.pi / 2  # the robot has turned left on the spot
    offsets, distances = [], []
    for k in range(round(8.0 / DT)):
        position, velocity = step(WALK, position, velocity, base, heading, 0.0, DT)
        if k % 240 == 0:
            offsets.append(abs(math.atan2(float(position[0]), -float(position[1]))))  # off the -y axis
            distances.append(float(np.hypot(*position)))
    assert offsets[0] > math.radians(85)  # it takes them time: seconds, not a jump
    assert offsets[-1] < math.radians(5)  # then they are behind the robot again
    assert offsets[2] > math.exp(-2.0 / WALK.side_time) * offsets[0]  # no faster than side_time (and the
    # acceleration limit) lets them
    assert max(distances) - min(distances) < 0.05  # round the robot, at their distance


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="minimum <= stop < near <= far"):
        Walk(near=0.5, stop=0.6)
    with pytest.raises(ValueError, match="positive"):
        Walk(pull_time=0.0)
