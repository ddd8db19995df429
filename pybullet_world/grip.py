"""The user's grip on the handle: a fixed constraint, of bounded force, from the IMU frame to the hand.

The paper assumes the hand frame coincides with the IMU frame (sec. 3.1): the grip point is the IMU's
origin. The handle keeps the orientation it had relative to the hand when it was grasped.
"""

from __future__ import annotations

import numpy as np
import pybullet as p
from numpy.typing import NDArray

from pybullet_world.rotations import matrix, quat

MAX_FORCE = 150.0  # N: a firm grip; beyond it the handle slips rather than dragging the robot wildly


class Grip:
    def __init__(self, client: int, body: int, link: int, max_force: float = MAX_FORCE) -> None:
        self.client, self.body, self.link, self.max_force = client, body, link, max_force
        self.constraint: int | None = None
        self._relative = np.eye(3)

    @property
    def held(self) -> bool:
        return self.constraint is not None

    def grasp(self, hand: NDArray[np.float64], hand_rot: NDArray[np.float64]) -> None:
        """Close the hand on the handle where it is; the constraint then pulls it to the hand."""
        if self.constraint is not None:
            return
        s = p.getLinkState(self.body, self.link, computeForwardKinematics=True, physicsClientId=self.client)
        handle_rot = matrix(s[5])
        self._relative = hand_rot.T @ handle_rot
        self.constraint = p.createConstraint(self.body, self.link, -1, -1, p.JOINT_FIXED, (0, 0, 0),
                                             (0, 0, 0), tuple(hand), physicsClientId=self.client)
        self.move(hand, hand_rot)

    def move(self, hand: NDArray[np.float64], hand_rot: NDArray[np.float64]) -> None:
        if self.constraint is not None:
            p.changeConstraint(self.constraint, tuple(hand), quat(hand_rot @ self._relative),
                               maxForce=self.max_force, physicsClientId=self.client)

    def release(self) -> None:
        if self.constraint is not None:
            p.removeConstraint(self.constraint, physicsClientId=self.client)
            self.constraint = None
