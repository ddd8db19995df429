"""Odometry and localisation (core/odometry.py, core/localisation.py): the exact arc, the drives'
wrapping counters, fixes converging to the truth, the jump gate and the relocation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core import description
from core.description import wrap_pi
from core.drives import WheelGeometry
from core.localisation import Fix, Localiser
from core.navigation_config import NavigationConfig
from core.odometry import INT32, Pose2, WheelOdometry, arc, count_delta

DESC = description.load()
GEOMETRY = WheelGeometry.from_description(DESC)
PARAMS = NavigationConfig.from_description(DESC).localisation
DT = 1.0 / DESC.control.rate_hz
COUNTS_PER_M = GEOMETRY.gear_ratio * GEOMETRY.encoder_counts / (2 * math.pi * GEOMETRY.wheel_radius)

wheel_speed = st.floats(-1.5, 1.5)


@given(wheel_speed, wheel_speed, st.floats(0.01, 20.0), st.integers(1, 500), st.floats(-math.pi, math.pi))
def test_odometry_is_exact_for_constant_wheel_speeds(vl: float, vr: float, duration: float, steps: int,
                                                     heading: float) -> None:
    odo = WheelOdometry(GEOMETRY)
    odo.pose = Pose2(0.3, -0.2, heading)
    for _ in range(steps):
        odo.integrate(vl * duration / steps, vr * duration / steps)
    v, w = (vl + vr) / 2, (vr - vl) / GEOMETRY.track_width
    if abs(w) > 1e-6:  # the closed-form arc
        x = 0.3 + v / w * (math.sin(heading + w * duration) - math.sin(heading))
        y = -0.2 - v / w * (math.cos(heading + w * duration) - math.cos(heading))
    else:
        x, y = 0.3 + v * duration * math.cos(heading), -0.2 + v * duration * math.sin(heading)
    assert odo.pose.x == pytest.approx(x, abs=1e-9 * (1 + abs(v) * duration))
    assert odo.pose.y == pytest.approx(y, abs=1e-9 * (1 + abs(v) * duration))
    assert wrap_pi(odo.pose.heading - heading - w * duration) == pytest.approx(0.0, abs=1e-9)
    assert odo.distance == pytest.approx(abs(v) * duration)


def raw(n: int) -> int:
    """The INTEGER32 a drive reports for a position of n increments."""
    return (n + 2**31) % INT32 - 2**31


@given(st.integers(-(2**31), 2**31 - 1), st.integers(-(2**30), 2**30))
def test_count_delta_crosses_the_int32_wrap(start: int, delta: int) -> None:
    assert count_delta(raw(start + delta), raw(start)) == delta


def test_positions_in_counts_give_metres() -> None:
    odo = WheelOdometry(GEOMETRY, signs=(1, -1))  # the right drive mounted mirrored
    odo.update(2**31 - 1000, 5000)
    n = round(COUNTS_PER_M)  # one metre of wheel travel
    pose = odo.update(raw(2**31 - 1000 + n), 5000 - n)  # the left counter wraps
    assert (pose.x, pose.y, pose.heading) == pytest.approx((1.0, 0.0, 0.0), abs=1e-6)


def drive(loc: Localiser, odo: WheelOdometry, truth: Pose2, t: float, v: float, w: float,
          scale: float) -> tuple[Pose2, float]:
    """One cycle: the truth moves; the odometry sees the wheels through a radius error of `scale`."""
    half = GEOMETRY.track_width / 2
    odo.integrate((v - w * half) * DT * (1 + scale), (v + w * half) * DT * (1 - scale))
    truth = arc(truth, v * DT, w * DT)
    t += DT
    loc.predict(t, odo.pose, odo.distance)
    return truth, t


@settings(max_examples=30, deadline=None)
@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(-math.pi, math.pi), st.floats(0.0, 1.0),
       st.floats(-1.0, 1.0), st.floats(-0.005, 0.005))
def test_perfect_fixes_converge_to_the_truth(x0: float, y0: float, h0: float, v: float, w: float,
                                             scale: float) -> None:
    """Exact fixes; each wheel's odometry off by up to 0.5 % the other way (at 1 m/s its heading drifts
    0.9 deg/s, 9 deg in the 10 s): the estimate settles within 1 cm and 1 deg (a Kalman filter's lag
    behind a drift it models as a random walk: 0.6 deg at the worst corner)."""
    loc, odo = Localiser(PARAMS), WheelOdometry(GEOMETRY)
    truth, t = Pose2(x0, y0, h0), 0.0
    loc.predict(t, odo.pose, 0.0)
    pos, head = [], []
    for k in range(500):  # 10 s, a fix every 0.1 s
        truth, t = drive(loc, odo, truth, t, v, w, scale)
        if k % 5 == 0:
            assert loc.fix(Fix(t, truth.x, truth.y, truth.heading)) in ("initial", "accepted")
        e = loc.pose(odo.pose)
        pos.append(math.hypot(e.x - truth.x, e.y - truth.y))
        head.append(abs(wrap_pi(e.heading - truth.heading)))
    assert max(pos[-100:]) < 0.01 and max(head[-100:]) < math.radians(1.0)
    if scale == 0.0:  # exact odometry too: exact at every cycle
        assert max(pos) < 1e-9 and max(head) < 1e-9


def settled(seconds: float = 3.0) -> tuple[Localiser, WheelOdometry, Pose2, float]:
    loc, odo = Localiser(PARAMS), WheelOdometry(GEOMETRY)
    truth, t = Pose2(1.0, 1.5, 0.5), 0.0
    loc.predict(t, odo.pose, 0.0)
    for k in range(round(seconds / DT)):
        truth, t = drive(loc, odo, truth, t, 0.3, 0.2, 0.0)
        if k % 5 == 0:
            loc.fix(Fix(t, truth.x, truth.y, truth.heading))
    return loc, odo, truth, t


def test_the_gate_rejects_a_single_outlier() -> None:
    loc, odo, truth, t = settled()
    before = loc.pose(odo.pose)
    assert loc.fix(Fix(t, truth.x + 0.5, truth.y - 0.3, truth.heading)) == "rejected"
    assert loc.pose(odo.pose) == before  # nothing of it taken in
    for k in range(50):
        truth, t = drive(loc, odo, truth, t, 0.3, 0.2, 0.0)
        if k % 5 == 0:
            assert loc.fix(Fix(t, truth.x, truth.y, truth.heading)) == "accepted"
    e = loc.pose(odo.pose)
    assert math.hypot(e.x - truth.x, e.y - truth.y) < 1e-3
    assert (loc.rejected, loc.relocated) == (1, 0)


def test_a_consistent_jump_is_confirmed_and_the_robot_relocates() -> None:
    """The wheels slipped 0.6 m (or the robot was carried): the fixes agree with each other, not with the
    estimate; after `confirm` of them the estimate follows the map."""
    loc, odo, truth, t = settled()
    truth = Pose2(truth.x + 0.6, truth.y, truth.heading + 0.3)
    outcomes = []
    for k in range(5 * PARAMS.confirm + 5):
        truth, t = drive(loc, odo, truth, t, 0.3, 0.2, 0.0)
        if k % 5 == 0:
            outcomes.append(loc.fix(Fix(t, truth.x, truth.y, truth.heading)))
    assert outcomes[:PARAMS.confirm] == ["rejected"] * (PARAMS.confirm - 1) + ["relocated"]
    assert set(outcomes[PARAMS.confirm:]) == {"accepted"}
    e = loc.pose(odo.pose)
    assert math.hypot(e.x - truth.x, e.y - truth.y) < 1e-3


def test_outliers_that_disagree_with_each_other_never_relocate() -> None:
    loc, odo, truth, t = settled()
    rng = np.random.default_rng(3)
    for k in range(200):
        truth, t = drive(loc, odo, truth, t, 0.3, 0.2, 0.0)
        if k % 5 == 0:
            dx, dy = rng.uniform(0.5, 1.5, 2) * rng.choice([-1, 1], 2)
            assert loc.fix(Fix(t, truth.x + dx, truth.y + dy, truth.heading)) == "rejected"
    assert loc.relocated == 0


def test_a_late_fix_is_placed_at_its_own_time() -> None:
    loc, odo, truth, t = settled()
    past, t_past = truth, t
    for _ in range(3):  # 60 ms on at 0.3 m/s: 18 mm
        truth, t = drive(loc, odo, truth, t, 0.3, 0.2, 0.0)
    before = loc.pose(odo.pose)
    assert loc.fix(Fix(t_past, past.x, past.y, past.heading)) == "accepted"
    after = loc.pose(odo.pose)
    assert math.hypot(after.x - before.x, after.y - before.y) < 1e-6  # it agreed: no correction
