"""The faults that happen in the world, not in a device: the user's hand (`grip.*`) and what stands
between the user and the Kinect (`kinect.occlusion`). The user's come through their intent (a policy
that lets go, or pushes the hand past the arm's reach, which makes the user let go: pybullet_world's
user model); an occluder is a board in the ray caster's scene, which the Kinect's depth sees."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from hil.devices.kinect import NAME as KINECT
from hil.faults.fault import Fault
from hil.faults.kind import FaultKind, Param
from hil.faults.runner import InForce
from pybullet_world.policy import UserCommand, UserObservation, UserPolicy

USER = "user"
OCCLUDED = KINECT  # the Kinect's view of the user
BOARD = (0.02, 0.35, 1.0)  # m, half extents: a 0.7 m x 2 m board (a door, a passer-by), 4 cm thick
PARKED = (0.0, 0.0, -10.0)  # under the floor: seen by nothing
USER_HALF_WIDTH = 0.2  # m: half the user's shoulders, what `coverage` is of

KINDS = (
    FaultKind("grip.release", "the user lets go of the handle (it falls) and takes it again after", (USER,),
              needs_duration=True),
    FaultKind("grip.push", "the hand pushed forward by `by` m: past the arm's reach, the user lets go",
              (USER,), (Param("by", 0.5, 0.0, 2.0, help="m"),), needs_duration=True),
    FaultKind("kinect.occlusion", "a board between the user and the Kinect, covering `coverage` of the "
              "user's width", (OCCLUDED,), (Param("coverage", 1.0, 0.1, 1.0),
                                            Param("at", 0.55, 0.5, 0.8, help="m from the Kinect")),
              needs_duration=True),
)


class UserFaults(InForce):
    """The user's policy, with the grip faults in force: what the user means to do, changed."""

    def __init__(self, policy: UserPolicy) -> None:
        super().__init__()
        self.policy = policy

    def command(self, obs: UserObservation) -> UserCommand:
        cmd = self.policy.command(obs)
        for f in self.active:
            if f.kind == "grip.release":
                cmd = dataclasses.replace(cmd, grip=False)
            else:
                cmd = dataclasses.replace(cmd, hand_forward=cmd.hand_forward + float(f.params["by"]))
        return cmd


class Occluder:
    """A board stood on the floor between the Kinect and the user's torso while the fault lasts, placed
    where it is when the fault starts (a door, a passer-by who stops)."""

    def __init__(self, world: Any) -> None:
        self.world = world
        self.handle = world.scene().add_box(PARKED, BOARD)

    def start(self, f: Fault) -> None:
        w = self.world
        origin, _ = w.camera()
        torso = np.asarray(w.user.skeleton(w.t).torso, dtype=float)
        line = torso[:2] - origin[:2]
        distance = float(np.linalg.norm(line))
        ahead = line / distance
        side = np.array([-ahead[1], ahead[0]])
        # coverage 1: the board straight across the line of sight; less: moved aside until only that
        # share of the user's width is behind it (0: its edge at the user's side)
        at = min(float(f.params["at"]), distance - 0.08)  # in front of the user, whatever the fault says
        aside = (1.0 - float(f.params["coverage"])) * (at * USER_HALF_WIDTH / distance + BOARD[1])
        centre = origin[:2] + at * ahead + aside * side
        c, s = ahead
        rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        w.scene().set_box(self.handle, (centre[0], centre[1], BOARD[2]), BOARD, rotation)

    def end(self, f: Fault) -> None:
        self.world.scene().set_box(self.handle, PARKED, BOARD)
