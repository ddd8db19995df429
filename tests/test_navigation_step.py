"""The navigation's per-cycle step (core/navigation.py) as the app drives it: the drives' TPDO feedback
(raw INTEGER32 positions) -> odometry stamped at the SYNC that sampled it, StarGazer fixes at their
own core time, the modes' holds, the telemetry's "navigation" object."""

from __future__ import annotations

import json
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from core import description
from core.app_report import navigation_message
from core.controller import Gains
from core.drivers.cia402 import Feedback
from core.drivers.hokuyo import LaserScan
from core.drivers.stargazer import StarGazerFix
from core.drives import WheelGeometry
from core.navigation import Navigation, laser_window
from core.navigation_config import NavigationConfig
from core.odometry import INT32, Pose2, arc
from core.outputs import Output, Reason
from core.waypoints import WaypointParams

DESC = description.load()
NAV = NavigationConfig.from_description(DESC)
GEOMETRY = WheelGeometry.from_description(DESC)
SIGNS = (1, -1)  # the drives' default: the right motor mounted mirrored
GAINS = Gains(speed=1.0, turn=1.5)
DT = 1.0 / DESC.control.rate_hz
IDLE = Output(0.0, 0.0, math.nan, Reason.NOT_STARTED, None)  # the lead's outputs when nobody leads
SQUARE = ((1.0, 1.0), (1.0, 2.0), (2.0, 2.0), (2.0, 1.0))


class Base:
    """A differential base that drives exact arcs and reports its motors' INTEGER32 positions as a
    CiA 402 drive's TPDO2 would, sampled at each SYNC."""

    def __init__(self, start: Pose2, offsets: tuple[int, int] = (0, 0)) -> None:
        self.pose = start
        self.wheel = [0.0, 0.0]  # m rolled by each wheel
        self.offsets = offsets  # the motors' positions at power-up
        self.sampled = 0

    def drive(self, v: float, omega: float, dt: float) -> None:
        half = GEOMETRY.track_width / 2.0
        left, right = (v - omega * half) * dt, (v + omega * half) * dt
        self.wheel[0] += left
        self.wheel[1] += right
        self.pose = arc(self.pose, (left + right) / 2.0, (right - left) / GEOMETRY.track_width)

    def feedback(self) -> tuple[Feedback, Feedback]:
        """What a SYNC makes both drives send (position in motor increments, each drive's sign)."""
        self.sampled += 1
        per_m = GEOMETRY.gear_ratio * GEOMETRY.encoder_counts / (2.0 * math.pi * GEOMETRY.wheel_radius)
        out = []
        for side in (0, 1):
            raw = (round(SIGNS[side] * self.wheel[side] * per_m) + self.offsets[side]) % INT32
            out.append(Feedback(0x27, 0, raw - INT32 if raw >= INT32 // 2 else raw, 0, self.sampled,
                                self.sampled))
        return out[0], out[1]


def navigation(mode: str, course: WaypointParams | None = None) -> Navigation:
    return Navigation(mode, NAV, course, DESC.control, GAINS, GEOMETRY, SIGNS)


def fix_of(p: Pose2) -> StarGazerFix:
    return StarGazerFix(0.0, p.x, p.y, p.heading, 1, 2.0)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 1.0), st.floats(-1.0, 1.0)), min_size=5, max_size=60),
       st.lists(st.floats(0.0, 0.999), min_size=1, max_size=30),
       st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), st.floats(-math.pi, math.pi),
       st.integers(-(2**31), 2**31 - 1), st.integers(-(2**31), 2**31 - 1))
def test_exact_fixes_at_their_own_time_give_the_exact_pose(commands: list[tuple[float, float]],
                                                           phases: list[float], x: float, y: float,
                                                           heading: float, left0: int, right0: int) -> None:
    """Exact wheels and exact fixes taken anywhere between two cycles: the estimate is the truth at the
    SYNC that sampled the feedback, every cycle, whatever the motors' start counts (wraps included).
    Stamping the feedback with the cycle's own time would be off by a cycle's motion (up to 2 cm)."""
    base = Base(Pose2(x, y, heading), (left0, right0))
    nav = navigation("lead")
    feedback = (Feedback(0, 0, 0, 0, 0), Feedback(0, 0, 0, 0, 0))  # before the first SYNC's answer
    sampled_at: Pose2 | None = None
    for k, (v, omega) in enumerate(commands):
        t = k * DT
        phase = phases[k % len(phases)]
        nav.step(t, *feedback, IDLE, "not_started")
        state = nav.state()
        if state.estimate is not None:
            assert sampled_at is not None
            assert math.hypot(state.estimate.x - sampled_at.x, state.estimate.y - sampled_at.y) < 1e-4
            assert abs(math.remainder(state.estimate.heading - sampled_at.heading, math.tau)) < 1e-5
        # the SYNC at t samples the wheels; the base then drives the cycle, a fix comes in on the way
        feedback, sampled_at = base.feedback(), base.pose
        base.drive(v, omega, phase * DT)
        nav.add_fix(t + phase * DT, fix_of(base.pose))
        base.drive(v, omega, (1.0 - phase) * DT)
    assert nav.state().ready and nav.state().rejected == 0


def test_odometry_waits_for_both_drives_positions() -> None:
    """A drive whose TPDO2 has not come yet (positions 0, or unchanged) leaves the odometry where it is:
    its position reads 0 before the first frame, which would be a jump of its whole count."""
    nav = navigation("lead")
    none = Feedback(0x27, 0, 0, 0, 0, 0)
    nav.step(0.0, none, none, IDLE, "")
    nav.step(DT, Feedback(0x27, 0, 10**6, 0, 1, 1), none, IDLE, "")
    assert nav.state().odometry == Pose2(0.0, 0.0, 0.0)
    nav.step(2 * DT, Feedback(0x27, 0, 10**6, 0, 1, 1), Feedback(0x27, 0, -(10**6), 0, 1, 1), IDLE, "")
    nav.step(3 * DT, Feedback(0x27, 0, 2 * 10**6, 0, 2, 2), Feedback(0x27, 0, -2 * 10**6, 0, 2, 2), IDLE, "")
    metres = GEOMETRY.wheel_rad_s(10**6) * GEOMETRY.wheel_radius
    assert nav.state().odometry.x == metres  # one interval, straight ahead (the right motor mirrored)


def test_stand_holds_the_drives_at_zero_and_keeps_localising() -> None:
    base = Base(Pose2(1.0, 1.5, math.pi / 2))
    nav = navigation("stand")
    live = Output(0.3, 0.4, 0.8, Reason.LIVE, None)  # a user leading hard: still no motion
    feedback = base.feedback()
    for k in range(50):
        cmd = nav.step(k * DT, *feedback, live, "")
        assert (cmd.v, cmd.omega, cmd.hold) == (0.0, 0.0, "stand")
        nav.add_fix(k * DT + 0.5 * DT, fix_of(base.pose))
        feedback = base.feedback()
    state = nav.state()
    # a fix waits for the odometry of a later SYNC than its own time: the last two are not fused yet
    assert state.ready and state.fixes == 48 and state.estimate is not None
    assert math.hypot(state.estimate.x - 1.0, state.estimate.y - 1.5) < 1e-9


def drive_course(nav: Navigation, base: Base, cycles: int,
                 fix_every: int = 5) -> list[tuple[str, float, float]]:
    """Closed loop in free space: the navigation's commands drive the base; (hold, v, ω) per cycle."""
    out = []
    feedback = base.feedback()
    for k in range(cycles):
        cmd = nav.step(k * DT, *feedback, IDLE, "")
        out.append((cmd.hold, cmd.v, cmd.omega))
        base.drive(cmd.v, cmd.omega, DT / 2)
        if k % fix_every == 0:
            nav.add_fix(k * DT + DT / 2, fix_of(base.pose))
        base.drive(cmd.v, cmd.omega, DT / 2)
        feedback = base.feedback()
    return out


def test_waypoints_mode_holds_for_its_first_fix_then_drives_every_lap_and_stops() -> None:
    course = WaypointParams.course(SQUARE, 2, NAV.following)
    nav = navigation("waypoints", course)
    base = Base(Pose2(1.0, 0.6, math.pi / 2))
    first = nav.step(0.0, *base.feedback(), IDLE, "")
    assert first.hold == "no_fix" and nav.state().estimate is None and nav.state().waypoint == 0
    log = drive_course(nav, base, 3000)
    assert nav.follower is not None
    reached = [(r.lap, r.index) for r in nav.follower.reached]
    assert reached == [(lap, i) for lap in range(2) for i in range(4)]
    assert all(r.distance <= course.reach_radius for r in nav.follower.reached)
    state = nav.state()
    assert state.done and state.waypoint is None and state.lap == 2
    assert log[-1] == ("done", 0.0, 0.0)
    assert all(v <= course.speed + 1e-12 for _, v, _ in log)
    # the user's outputs hold nothing in this mode: IDLE says not_started all along
    assert not any(h == "not_started" for h, _, _ in log)


def test_a_hold_from_the_app_stops_the_waypoints_within_the_limits() -> None:
    course = WaypointParams.course(SQUARE, 1, NAV.following)
    nav = navigation("waypoints", course)
    base = Base(Pose2(1.0, 0.6, math.pi / 2))
    drive_course(nav, base, 150)
    feedback = base.feedback()
    v = nav.controller.ramps.v
    assert v > 0.2
    steps = 0
    while v > 0.0:
        cmd = nav.step((150 + steps) * DT, *feedback, IDLE, "stream_lost:stargazer")
        assert cmd.hold == "stream_lost:stargazer" and v - cmd.v <= DESC.control.max_accel * DT + 1e-12
        v, steps = cmd.v, steps + 1
        base.drive(cmd.v, cmd.omega, DT)
        feedback = base.feedback()
    assert steps == math.ceil(0.3 / (DESC.control.max_accel * DT) - 1e-9)


def test_lead_mode_is_eq_22_23_through_vfh() -> None:
    nav = navigation("lead")
    live = Output(0.0, 0.2, 0.5, Reason.LIVE, None)  # hand 0.2 rad to the user's right, user 0.5 m away
    cmd = nav.step(0.0, Feedback(0, 0, 0, 0, 0), Feedback(0, 0, 0, 0, 0), live, "")
    assert cmd.hold == "" and cmd.p_e == DESC.control.desired_distance - 0.5
    assert abs(cmd.h_e + 0.2) < 1e-12  # O_T' = -O_T: a clockwise turn
    held = nav.step(DT, Feedback(0, 0, 0, 0, 0), Feedback(0, 0, 0, 0, 0), live, "grip_lost")
    assert held.hold == "grip_lost" and math.isnan(held.p_e)


def test_vfh_takes_the_laser_between_minus_and_plus_90_degrees() -> None:
    angles = np.radians(np.arange(-135.0, 135.0 + 1e-9, 0.25))
    scan = LaserScan(0.0, angles, np.arange(angles.size, dtype=float), 0)
    ranges, kept = laser_window(scan)
    assert kept[0] == -math.pi / 2 and kept[-1] == math.pi / 2 and kept.size == 721
    assert np.array_equal(ranges, scan.ranges[180:901])


def test_the_telemetry_object_is_the_contracts() -> None:
    course = WaypointParams.course(SQUARE, 1, NAV.following)
    nav = navigation("waypoints", course)
    base = Base(Pose2(1.0, 0.6, math.pi / 2))
    before = navigation_message(nav.state())
    assert before["estimate"] is None and before["localiser"]["ready"] is False
    drive_course(nav, base, 20)
    msg = navigation_message(nav.state())
    assert set(msg) == {"mode", "estimate", "odometry", "h_vfh", "steering", "waypoint", "lap", "done",
                        "localiser"}
    assert set(msg["estimate"]) == set(msg["odometry"]) == {"x", "y", "heading"}
    assert set(msg["localiser"]) == {"ready", "fixes", "rejected", "relocated"}
    assert (msg["mode"], msg["waypoint"], msg["lap"], msg["done"]) == ("waypoints", 0, 0, False)
    assert msg["steering"] == "target" and msg["localiser"]["fixes"] == 4
    json.dumps(msg, allow_nan=False)  # plain JSON types
