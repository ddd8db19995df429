"""The differential drive: equal torques go straight, opposite torques turn in place; wheel states."""

from __future__ import annotations

import math

import numpy as np
import pytest
from world_helpers import DESC, LET_GO, drive, hold_linkage, world

from pybullet_world import linkage
from pybullet_world.world import World


def rigid_world() -> World:
    """The linkage held straight forward over the robot (all theta = 0), on the centre line: a
    sideways centre of mass would, rightly, turn the robot under equal torques while accelerating."""
    w = world(LET_GO)
    linkage.reset(w.client, w.robot.lead, [0.0] * 8)
    hold_linkage(w)
    w.step(60)
    return w


def test_equal_wheel_torques_drive_straight() -> None:
    with rigid_world() as w:
        start, wheel0 = w.pose(), w.wheels().left.angle
        w.robot.set_wheel_torques(8.0, 8.0)
        w.step(480)
        end = w.pose()
        travel = end.position[:2] - start.position[:2]
        heading = np.array([math.cos(start.yaw), math.sin(start.yaw)])
        assert travel @ heading > 0.5
        assert abs(travel @ np.array([-heading[1], heading[0]])) < 0.005 * np.linalg.norm(travel)
        assert abs(math.remainder(end.yaw - start.yaw, 2 * math.pi)) < 0.005
        left, right = w.wheels().left, w.wheels().right
        assert left.speed > 1.0
        assert right.speed == pytest.approx(left.speed, rel=0.01)
        # Rolling without slip: the wheel turns through the distance over the radius.
        rolled = (left.angle - wheel0) * DESC.base.wheel_radius
        assert rolled == pytest.approx(float(travel @ heading), rel=0.02)


def test_opposite_wheel_torques_turn_in_place() -> None:
    with rigid_world() as w:
        start = w.pose()
        w.robot.set_wheel_torques(-8.0, 8.0)
        turned, last = 0.0, start.yaw
        for _ in range(480):
            w.step()
            turned += math.remainder(w.pose().yaw - last, 2 * math.pi)
            last = w.pose().yaw
        assert turned > 1.0  # left wheel back, right forward: counter-clockwise
        assert np.linalg.norm(w.pose().position[:2] - start.position[:2]) < 0.01


def test_the_speed_loop_holds_a_speed_and_the_load_balances_the_torque() -> None:
    with rigid_world() as w:
        drive(w, 0.5, 0.0, 3.0)
        wheels = w.wheels()
        for wheel in (wheels.left, wheels.right):
            assert wheel.speed == pytest.approx(0.5 / DESC.base.wheel_radius, rel=0.01)
            # At constant speed nothing goes into the wheel's own inertia: the load is the torque.
            assert wheel.load == pytest.approx(wheel.torque, abs=0.05)


def test_pose_truth_places_the_robot_frame_on_the_floor_and_the_stargazer_on_it() -> None:
    with rigid_world() as w:
        pose = w.pose()
        assert abs(pose.position[2]) < 0.002
        assert np.allclose(pose.stargazer, pose.position + pose.rotation @ DESC.stargazer.xyz)


def test_a_rough_floor_shakes_the_base() -> None:
    shake = {}
    for floor in ("flat", "rough"):
        with world(LET_GO, floor=floor, seed=1, start=(1.0, 0.8, 0.0)) as w:
            linkage.reset(w.client, w.robot.lead, [0.0] * 8)
            hold_linkage(w)
            servo = drive(w, 0.8, 0.0, 1.0)  # accelerating pitches the base on its casters: skip it
            rates = []
            for _ in range(600):
                drive(w, 0.8, 0.0, w.dt, servo)
                rates.append(float(np.hypot(*w.pose().angular_velocity[:2])))
            shake[floor] = float(np.sqrt(np.mean(np.square(rates))))
    assert shake["rough"] > 0.05  # rad/s of roll/pitch rate, RMS
    assert shake["rough"] > 10 * shake["flat"]
