"""What the user wants to do: a policy turns what the user senses into steering motions (Figure 5).

Figure 5: hand pushed forward = speed up, pulled back = slow down, moved left/right = turn. Offsets are
from the user's neutral grip, in the user's heading frame, so bending at the waist leaves the hand where
it is (the paper detects the bend from the shoulder-hand angle, theta_V > 45 deg).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from pybullet_world.rotations import clamp, norm


@dataclass(frozen=True)
class UserCommand:
    hand_forward: float = 0.0  # m, + pushes towards the robot (speed up), - pulls back (slow down)
    hand_left: float = 0.0  # m, + left turn, - right turn
    hand_up: float = 0.0  # m, + raises the hand above the neutral grip, - lowers it (below the torso: gated)
    waist_bend: float = 0.0  # rad forward
    grip: bool = True


@dataclass(frozen=True)
class UserObservation:
    """What the user senses: own position/heading/speed and where the robot is and is heading."""

    t: float
    position: NDArray[np.float64]  # pelvis, world xy
    heading: float
    speed: float
    robot_position: NDArray[np.float64]  # world xy
    robot_heading: float
    robot_speed: float


class UserPolicy(Protocol):
    def command(self, obs: UserObservation) -> UserCommand: ...


@dataclass(frozen=True)
class Segment:
    """From time `start` (s) on, the user does `command`."""

    start: float
    command: UserCommand


class ScriptedPolicy:
    """A timed script of commands (the last segment that has started applies)."""

    def __init__(self, segments: Sequence[Segment]) -> None:
        if any(b.start < a.start for a, b in itertools.pairwise(segments)):
            raise ValueError("script segments must be in time order")
        self.segments = list(segments)

    def command(self, obs: UserObservation) -> UserCommand:
        current = UserCommand()
        for seg in self.segments:
            if seg.start <= obs.t:
                current = seg.command
        return current


def _wrap(a: float) -> float:
    return math.remainder(a, 2 * math.pi)


class GoalSeekingPolicy:
    """Heads for each goal in turn at a chosen pace: pushes or pulls the hand for pace, moves it sideways
    towards the goal's bearing. Gains are the hand offset per unit of error, offsets are clipped to what
    an arm does comfortably."""

    def __init__(self, goals: Sequence[tuple[float, float]], pace: float, reach: float = 0.5,
                 speed_gain: float = 0.2, turn_gain: float = 0.15, max_forward: float = 0.1,
                 max_side: float = 0.15) -> None:
        self.goals = [np.asarray(g, dtype=float) for g in goals]
        self.pace, self.reach = pace, reach
        self.speed_gain, self.turn_gain = speed_gain, turn_gain
        self.max_forward, self.max_side = max_forward, max_side
        self.current = 0

    def command(self, obs: UserObservation) -> UserCommand:
        while self.current < len(self.goals) and norm(
                self.goals[self.current] - obs.robot_position) < self.reach:
            self.current += 1
        if self.current == len(self.goals):
            return UserCommand(hand_forward=-self.max_forward)  # arrived: pull back to stop
        to_goal = self.goals[self.current] - obs.robot_position
        bearing = _wrap(math.atan2(to_goal[1], to_goal[0]) - obs.robot_heading)
        forward = clamp(self.speed_gain * (self.pace - obs.robot_speed), -self.max_forward, self.max_forward)
        side = clamp(self.turn_gain * bearing, -self.max_side, self.max_side)
        return UserCommand(hand_forward=forward, hand_left=side)
