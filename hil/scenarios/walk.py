"""Scenario `walk`: no obstacles; the robot leads along a curved path (straight up the room, a right-hand
arc of 90 deg, straight on) and the user walks behind it, steering towards the same path's waypoints.

Until the core is attached, the robot is driven by a scripted drive command (v, omega) sent through the
emulated CiA 402 drives over CAN (hil.canbus.scripted_master), so the drives' motor model turns the wheels.
"""

from __future__ import annotations

from hil.rig import Scenario
from hil.rigfile import RigSpec
from hil.scenarios import evaluations
from pybullet_world.policy import GoalSeekingPolicy, ScriptedPolicy, UserPolicy

SPEED = 0.5  # m/s
ACCEL_TIME = 2.0  # s to reach SPEED
ARC_START, ARC_TIME, ARC_RATE = 4.0, 4.5, -0.35  # s, s, rad/s: about 90 deg to the right
WAYPOINTS = [(1.0, 3.0), (2.2, 4.3), (4.0, 4.5)]  # the path's corners, from the start (1, 1.5) facing +y


def drive_command(t: float) -> tuple[float, float]:
    v = SPEED * min(1.0, max(0.0, t) / ACCEL_TIME)
    w = ARC_RATE if ARC_START <= t < ARC_START + ARC_TIME else 0.0
    return v, w


def policy(spec: RigSpec) -> UserPolicy:
    if spec.policy == "none":
        return ScriptedPolicy([])
    return GoalSeekingPolicy(WAYPOINTS, pace=spec.pace)


SCENARIO = Scenario("walk", policy, drive_command, start_press=0.5,  # the lead starts 0.5 s in
                    evaluate=evaluations.walk)
