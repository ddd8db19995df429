"""The user behind the lead: seeded traits, the truth the metrics read (eq. 21, the Kinect's view), the
handle's reach, and the distance set by the robot's controller working against the user's own pace."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from world_helpers import DESC, drive, world

from core.controller import Gains, LeadController
from core.outputs import OutputRules, Skeleton, user_distance
from firmware_emulators.kinect import MAX_RANGE, MIN_RANGE
from pybullet_world.policy import GoalSeekingPolicy, ScriptedPolicy, Segment, UserCommand
from pybullet_world.raycast import Intrinsics
from pybullet_world.robot import WheelSpeedServo
from pybullet_world.traits import Traits
from pybullet_world.world import World


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_a_seed_gives_one_reproducible_adult_within_the_documented_ranges(seed: int) -> None:
    a, b = Traits.draw(seed, DESC.user), Traits.draw(seed, DESC.user)
    assert a == b
    assert 1.6 <= a.height <= 1.84 and 0.9 <= a.pace_factor <= 1.1 and a.handedness == "right"
    k = a.height / 1.75
    assert 0.91 * k * DESC.user.upper_arm <= a.upper_arm <= 1.09 * k * DESC.user.upper_arm
    assert 0.91 * k * DESC.user.lower_arm <= a.lower_arm <= 1.09 * k * DESC.user.lower_arm
    assert a.stop < a.near < a.far
    a.walk()  # a valid walking model


def test_seeds_vary_the_user_and_the_standard_user_is_the_descriptions() -> None:
    users = {Traits.draw(s, DESC.user) for s in range(20)}
    assert len({u.height for u in users}) >= 15 and len({u.pace_factor for u in users}) >= 15  # some clip
    std = Traits.standard(DESC.user)
    assert (std.upper_arm, std.lower_arm, std.handedness) == (DESC.user.upper_arm, DESC.user.lower_arm,
                                                             DESC.user.handedness)


def test_a_seeded_user_has_their_height_and_their_own_neutral_grip() -> None:
    tall = max((Traits.draw(s, DESC.user) for s in range(40)), key=lambda u: u.height)
    with world(traits=tall) as w:
        sk = w.user.skeleton(w.t)
        shoulders = (sk.left_shoulder[2] + sk.right_shoulder[2]) / 2
        assert shoulders == pytest.approx(1.45 * tall.height / 1.75, abs=0.03)
        assert float(np.linalg.norm(sk.right_hand - sk.right_shoulder)) == pytest.approx(tall.trim_speed,
                                                                                       abs=0.01)
    with pytest.raises(ValueError, match="right hand"):
        world(traits=Traits(1.7, 0.3, 0.27, 1.0, 0.7, 1.0, 0.62, "left"))


def test_the_truth_distance_is_eq_21_on_the_true_joints_and_the_user_starts_in_view() -> None:
    with world() as w:
        u = w.user_truth(MIN_RANGE, MAX_RANGE)
        sk = w.skeleton()
        o_d = user_distance(Skeleton(tuple(sk.left_shoulder), tuple(sk.right_shoulder), tuple(sk.torso)))
        assert u.distance == pytest.approx(o_d, abs=1e-9)
        assert 0.75 < u.distance < 0.95 and u.in_view and u.grip
        assert (u.x, u.y) == (w.user.position[0], w.user.position[1])


def test_in_view_is_the_kinects_field_of_view_and_range() -> None:
    k = Intrinsics.kinect_v1()
    half_h, half_v = math.atan(k.cx / k.fx), math.atan(k.cy / k.fy)
    assert math.degrees(2 * half_h) == pytest.approx(58.5) and math.degrees(2 * half_v) == pytest.approx(45.6)
    with world() as w:
        origin, rot = w.camera()

        def seen(x_angle: float, y_angle: float, depth: float) -> bool:
            cam = np.array([depth * math.tan(x_angle), depth * math.tan(y_angle), depth])
            return w.in_view(origin + rot @ cam, MIN_RANGE, MAX_RANGE)

        eps = math.radians(0.3)
        assert seen(0.0, 0.0, 1.0) and seen(half_h - eps, 0.0, 1.0) and seen(0.0, -(half_v - eps), 2.0)
        assert not seen(half_h + eps, 0.0, 1.0) and not seen(-(half_h + eps), 0.0, 1.0)
        assert not seen(0.0, half_v + eps, 1.0) and not seen(0.0, -(half_v + eps), 1.0)
        assert not seen(0.0, 0.0, MIN_RANGE - 0.01) and not seen(0.0, 0.0, MAX_RANGE + 0.01)
        behind = origin - rot @ np.array([0.0, 0.0, 1.0])
        assert not w.in_view(behind, MIN_RANGE, MAX_RANGE)
        # every point must be seen: one outside is enough to lose the skeleton
        inside = origin + rot @ np.array([0.0, 0.0, 1.0])
        assert not w.in_view(np.stack([inside, behind]), MIN_RANGE, MAX_RANGE)


def test_the_user_turns_out_of_view_when_the_robot_turns_on_the_spot_then_steps_back_into_it() -> None:
    with world(start=(2.5, 1.5, math.pi / 2)) as w:
        seen: list[bool] = []

        def look(w: World) -> None:
            seen.append(w.user_truth(MIN_RANGE, MAX_RANGE).in_view)

        servo = drive(w, 0.0, 0.8, 2.0, each=look)
        assert seen[0] and not seen[-1]  # about 90 deg: the user is beside the camera's view
        lost_at = seen.index(False) * w.dt
        assert 0.2 < lost_at < 1.2
        drive(w, 0.0, 0.0, 6.0, servo, each=look)
        assert seen[-1]  # they walked round behind it again


def test_the_arm_holds_the_handle_within_both_reaches_and_lets_go_beyond_them() -> None:
    # the user stands (pace 0): a robot driving off pulls them along, then out of reach
    stand = ScriptedPolicy([Segment(0.0, UserCommand(pace=0.0))])
    with world(stand, start=(1.0, 0.8, math.pi / 2)) as w:
        arm = w.user.dim.upper_arm + w.user.dim.lower_arm
        reach_ok, grips = [], []

        def sample(w: World) -> None:
            grips.append(w.user.command.grip)
            if w.user.command.grip and not w.user.let_go:
                base, _ = w.base_frame()
                shoulder = w.user.skeleton(w.t).right_shoulder
                # (the hand was placed before the step; the base has moved on by at most 3 mm since)
                reach_ok.append(np.linalg.norm(w.user.hand - shoulder) <= arm + 1e-6
                                and np.linalg.norm(w.user.hand - base) <= w.user.reach + 0.003)

        drive(w, 0.6, 0.0, 6.0, each=sample)
        assert all(reach_ok) and len(reach_ok) > 100
        assert grips[0] and not grips[-1] and w.user.let_go  # let go, and for good
        assert not w.grip.held  # the world released the handle


def _lead_run(gain: float, seconds: float) -> tuple[float, float, float]:
    """The core's output rules and lead controller on the true skeleton and hand (no sensors), the user
    walking up the room at 0.2 m/s: mean O_D, mean robot speed, mean O_S over the last half."""
    desc = DESC
    policy = GoalSeekingPolicy([(1.0, 5.5)], pace=0.2, max_forward=0.15, distance_gain=1.5, prefer=0.75)
    rules = OutputRules(desc.user, desc.outputs)
    rules.press_start()
    ctl = LeadController(desc.control, Gains(gain, 1.5))
    rows = []
    with World(desc, policy=policy, start=(1.0, 1.0, math.pi / 2)) as w:
        servo = WheelSpeedServo(w.robot)
        per = round(1.0 / desc.control.rate_hz / w.dt)
        v = omega = 0.0
        for k in range(round(seconds / w.dt)):
            if k % per == 0:
                sk = w.skeleton()
                joints = Skeleton(tuple(sk.left_shoulder), tuple(sk.right_shoulder), tuple(sk.torso))
                out = rules.compute(tuple(sk.right_hand), joints)
                cmd = ctl.step(out.o_s, out.o_t, out.o_d, out.reason.value)
                v, omega = cmd.v, cmd.omega
                rows.append((w.user_truth(MIN_RANGE, MAX_RANGE).distance, float(w.pose().velocity[1]),
                             out.o_s))
            servo.command(v, omega, w.dt)
            w.step()
    tail = np.array(rows[len(rows) // 2:])
    return float(tail[:, 0].mean()), float(tail[:, 1].mean()), float(tail[:, 2].mean())


@pytest.mark.slow
def test_the_mean_distance_comes_from_the_robots_controller_against_the_users_pace() -> None:
    (d1, v1, os1), (d3, v3, os3) = _lead_run(1.0, 14.0), _lead_run(3.0, 14.0)
    # the stiffer loop keeps to the user's 0.2 m/s; at 1/s the robot would need the user nearer than
    # their band to go that fast, so the user is held back (they yield, the robot sets the speed)
    assert v3 == pytest.approx(0.2, abs=0.02) and v1 < 0.2 - 0.03
    # both at eq. 23's equilibrium p_e = v / K_v: O_D = p_d + O_S - v / K_v, so the stiffer loop leads
    # the same user farther ahead (a user glued behind the lead would give one distance for both)
    assert d1 == pytest.approx(0.8 + os1 - v1 / 1.0, abs=0.02)
    assert d3 == pytest.approx(0.8 + os3 - v3 / 3.0, abs=0.02)
    assert d3 > d1 + 0.02
