"""The user: Figure 5's steering motions, a gait, a grip that holds while walking; the policies."""

from __future__ import annotations

import math

import numpy as np
import pytest
from world_helpers import DESC, drive, user_frame, world

from pybullet_world.policy import GoalSeekingPolicy, ScriptedPolicy, Segment, UserCommand, UserObservation
from pybullet_world.truth import SkeletonTruth
from pybullet_world.world import World


def cues(sk: SkeletonTruth) -> tuple[float, float, float]:
    """D_SH, theta_H, theta_V (eq. 13, 16, 17; deg) from the skeleton, worked out here."""
    v = sk.right_hand - sk.right_shoulder
    across = sk.left_shoulder - sk.right_shoulder
    n = np.cross(sk.right_shoulder - sk.left_shoulder, sk.torso - sk.left_shoulder)
    d = float(np.linalg.norm(v))
    theta_h = math.degrees(math.acos(across @ v / np.linalg.norm(across) / d))
    theta_v = math.degrees(math.acos(abs(n @ v) / np.linalg.norm(n) / d))
    return d, theta_h, theta_v


MOTIONS = [UserCommand(), UserCommand(hand_forward=0.1), UserCommand(hand_forward=-0.1),
           UserCommand(hand_left=0.15), UserCommand(hand_left=-0.15), UserCommand(waist_bend=1.0)]


def test_the_users_hand_makes_figure_5s_motions() -> None:
    script = ScriptedPolicy([Segment(1.5 * i, c) for i, c in enumerate(MOTIONS)])
    trim = DESC.outputs.trim_speed
    seen = []
    with world(script) as w:
        servo = drive(w, 0.0, 0.0, 1.4)  # the drives hold the robot still
        for _ in MOTIONS:
            sk = w.skeleton()
            assert w.handle_error() < 0.01
            seen.append((*cues(sk), sk.right_hand[2] > sk.torso[2]))
            drive(w, 0.0, 0.0, 1.5, servo)
    (d0, h0, v0, up0), (d_fwd, *_), (d_back, *_), (_, h_left, *_), (_, h_right, *_), bent = seen
    v_bend, up_bend = bent[2], bent[3]
    assert d0 == pytest.approx(trim, abs=0.01)  # the neutral grip is the default trim (eq. 18)
    assert h0 == pytest.approx(90.0, abs=2.0) and v0 < 45.0 and up0
    assert d_fwd > trim + 0.07 and d_back < trim - 0.07  # speed up / slow down
    assert h_left < 80.0 and h_right > 100.0  # turn left / right
    assert v_bend > 45.0 and up_bend  # the bend the paper detects by theta_V > 45 deg


def test_walking_the_user_keeps_the_hand_on_the_handle_with_a_gait() -> None:
    # Along y = 1, then a left turn of radius 2 m: clear of the walls and the cylinders.
    with world(start=(1.6, 1.0, 0.0)) as w:
        pelvis_z, left_hand_x, errors, due = [], [], [], []

        def sample(w: World) -> None:
            pelvis_z.append(w.user.pose["pelvis"][0][2])
            errors.append(w.handle_error())
            left_hand_x.append(user_frame(w, w.user.skeleton(w.t).left_hand)[0])
            due.append(w.user.gait.cadence(float(np.linalg.norm(w.user.velocity))) * w.dt)

        servo = drive(w, 0.8, 0.0, 1.0)
        steps0 = w.user.steps
        drive(w, 0.8, 0.4, 2.5, servo, sample)
        assert max(errors) < 0.005 and float(np.median(errors)) < 0.002
        speed = float(np.linalg.norm(w.user.velocity))
        assert speed == pytest.approx(0.8, abs=0.15)
        assert abs(w.user.steps - steps0 - sum(due)) <= 1.0  # steps at the gait's cadence
        assert 0.015 < max(pelvis_z) - min(pelvis_z) < 0.06  # a bounce of a few cm
        assert max(left_hand_x) - min(left_hand_x) > 0.1  # the free arm swings


def test_goal_seeking_pushes_for_pace_and_points_to_the_goal() -> None:
    policy = GoalSeekingPolicy([(1.0, 4.5), (4.0, 4.5)], pace=0.8)

    def obs(x: float, y: float, heading: float, speed: float) -> UserObservation:
        return UserObservation(0.0, np.zeros(2), 0.0, 0.0, np.array([x, y]), heading, speed)

    slow_ahead = policy.command(obs(1.0, 1.5, math.pi / 2, 0.2))
    assert slow_ahead.hand_forward > 0 and slow_ahead.hand_left == pytest.approx(0.0, abs=1e-9)
    fast_right_of = policy.command(obs(1.0, 1.5, math.pi / 2 + 0.5, 1.2))
    assert fast_right_of.hand_forward < 0 and fast_right_of.hand_left < 0  # goal to the right: turn right
    at_first = policy.command(obs(1.0, 4.4, 0.0, 0.8))
    assert policy.current == 1 and abs(at_first.hand_left) < 0.01  # next goal straight ahead
    assert policy.command(obs(3.9, 4.5, 0.0, 0.5)).hand_forward < 0  # arrived: pull back to stop


def test_a_script_must_be_in_time_order() -> None:
    with pytest.raises(ValueError, match="time order"):
        ScriptedPolicy([Segment(1.0, UserCommand()), Segment(0.5, UserCommand())])
