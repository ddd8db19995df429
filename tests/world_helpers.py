"""Shared set-ups for the world's tests."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from core import description
from pybullet_world.policy import ScriptedPolicy, Segment, UserCommand, UserPolicy
from pybullet_world.robot import WheelSpeedServo
from pybullet_world.world import World

DESC = description.load()
LET_GO = ScriptedPolicy([Segment(0.0, UserCommand(grip=False))])


def world(policy: UserPolicy | None = None, **kw: object) -> World:
    return World(DESC, policy=policy, **kw)  # type: ignore[arg-type]


def drive(w: World, v: float, omega: float, seconds: float, servo: WheelSpeedServo | None = None,
          each: Callable[[World], None] | None = None) -> WheelSpeedServo:
    """Run the robot's speed loop at (v, omega) for `seconds`, calling each(w) after every step."""
    servo = servo or WheelSpeedServo(w.robot)
    for _ in range(round(seconds / w.dt)):
        servo.command(v, omega, w.dt)
        w.step()
        if each is not None:
            each(w)
    return servo


def user_frame(w: World, point: np.ndarray) -> np.ndarray:
    """A world point in the user's heading frame (origin at the pelvis)."""
    pelvis, rot = w.user.pose["pelvis"]
    return (point - pelvis) @ rot


def hold_linkage(w: World) -> None:
    """Stiff position servos on the joints: the linkage moves with the robot as one body."""
    import pybullet as p

    lead = w.robot.lead
    p.setJointMotorControlArray(lead.body, lead.joints, p.POSITION_CONTROL,
                                targetPositions=list(w.joints().theta), forces=[500.0] * 8,
                                physicsClientId=w.client)
