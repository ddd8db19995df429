"""Waypoint following (the paper's test 2): the list of points in the landmark map, driven `laps` times;
a point counts as reached when the robot's estimated pose comes within `reach_radius` of it, and the
next one becomes the target. The follower gives VFH+ its target direction; VFH+ steers round obstacles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from core.config import Section
from core.odometry import Pose2


@dataclass(frozen=True)
class Following:
    """How the robot follows any course (the robot description's [waypoints])."""

    reach_radius: float  # m
    speed: float  # m/s, the forward speed asked for on the way (VFH+'s limits may lower it)

    @classmethod
    def from_section(cls, sec: Section) -> Following:
        f = cls(sec.number("reach_radius", min=0.01, max=10.0), sec.number("speed", min=0.0, max=3.0))  # m/s
        sec.finish()
        return f


@dataclass(frozen=True)
class WaypointParams:
    points: tuple[tuple[float, float], ...]  # m, world frame (the landmark map's)
    reach_radius: float  # m
    laps: int
    speed: float  # m/s

    @classmethod
    def course(cls, points: tuple[tuple[float, float], ...], laps: int,
               following: Following) -> WaypointParams:
        return cls(points, following.reach_radius, laps, following.speed)


def points(sec: Section, name: str) -> tuple[tuple[float, float], ...]:
    """A non-empty list of [x, y] pairs (m, world)."""
    raw = sec.raw(name)
    if not isinstance(raw, list) or not raw:
        raise sec.error(name, "expected a list of [x, y] pairs")
    out = []
    for i, pt in enumerate(raw):
        if (not isinstance(pt, list) or len(pt) != 2
                or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in pt)
                or not all(math.isfinite(v) and abs(v) <= 1000.0 for v in pt)):  # m: a building
            raise sec.error(name, f"point {i}: expected [x, y] in metres, got {pt!r}")
        out.append((float(pt[0]), float(pt[1])))
    return tuple(out)


@dataclass(frozen=True)
class Reached:
    lap: int  # 0-based
    index: int  # into points
    distance: float  # m, of the estimated pose from the point when it counted as reached


class WaypointFollower:
    def __init__(self, params: WaypointParams) -> None:
        self.params = params
        self.lap = 0
        self.index = 0
        self.reached: list[Reached] = []

    @property
    def done(self) -> bool:
        return self.lap >= self.params.laps

    @property
    def goal(self) -> tuple[float, float] | None:
        return None if self.done else self.params.points[self.index]

    def update(self, pose: Pose2) -> float | None:
        """The target direction (rad, world) from the estimated pose; None once every lap is driven.
        Every point within reach is passed at once (two points closer than the radius count together)."""
        while (goal := self.goal) is not None:
            d = math.hypot(goal[0] - pose.x, goal[1] - pose.y)
            if d > self.params.reach_radius:
                return math.atan2(goal[1] - pose.y, goal[0] - pose.x)
            self.reached.append(Reached(self.lap, self.index, d))
            self.index += 1
            if self.index == len(self.params.points):
                self.index, self.lap = 0, self.lap + 1
        return None
