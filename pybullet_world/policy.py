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
    pace: float | None = None  # m/s the user means to walk at; None: along with the robot, as fast as it goes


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


TURN_SLOWING = 0.25  # the share of their pace a user keeps while the goal is abeam or behind


class GoalSeekingPolicy:
    """Heads for each goal in turn at a chosen pace, walking at it (slower by cos(bearing), down to a
    quarter, while the goal is off to a side: a person slows for a turn): pushes or pulls
    the hand for pace, moves it sideways towards the goal's bearing. Gains are the hand offset per unit
    of error, offsets are clipped to what an arm does comfortably. `pace` is one speed, or one per goal
    (m/s). `distance_gain` (m of hand per m): the user also pushes forward while the lead base is nearer
    than `prefer` (m, from the pelvis, horizontal), telling the robot to go on."""

    def __init__(self, goals: Sequence[tuple[float, float]], pace: float | Sequence[float],
                 reach: float = 0.5, speed_gain: float = 0.2, turn_gain: float = 0.15,
                 max_forward: float = 0.1, max_side: float = 0.15, distance_gain: float = 0.0,
                 prefer: float = 0.75) -> None:
        self.goals = [np.asarray(g, dtype=float) for g in goals]
        self.paces = [float(pace)] * len(self.goals) if isinstance(pace, int | float) else list(pace)
        if len(self.paces) != len(self.goals):
            raise ValueError(f"{len(self.paces)} paces for {len(self.goals)} goals")
        self.reach = reach
        self.speed_gain, self.turn_gain, self.distance_gain = speed_gain, turn_gain, distance_gain
        self.max_forward, self.max_side, self.prefer = max_forward, max_side, prefer
        self.current = 0

    def command(self, obs: UserObservation) -> UserCommand:
        while self.current < len(self.goals) and norm(
                self.goals[self.current] - obs.robot_position) < self.reach:
            self.current += 1
        if self.current == len(self.goals):
            return UserCommand(hand_forward=-self.max_forward, pace=0.0)  # arrived: pull back, stop
        to_goal = self.goals[self.current] - obs.robot_position
        bearing = _wrap(math.atan2(to_goal[1], to_goal[0]) - obs.robot_heading)
        pace = self.paces[self.current] * max(TURN_SLOWING, math.cos(bearing))
        near = self.prefer - norm(obs.robot_position - obs.position)
        forward = clamp(self.speed_gain * (pace - obs.robot_speed) + self.distance_gain * near,
                        -self.max_forward, self.max_forward)
        side = clamp(self.turn_gain * bearing, -self.max_side, self.max_side)
        return UserCommand(hand_forward=forward, hand_left=side, pace=pace)
