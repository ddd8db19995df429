"""Wheel odometry of the differential base: the drives' motor positions -> the robot's pose in its
odometric frame (where it started, x forward, CCW heading), smooth by construction and drifting slowly.

Each interval is integrated as the arc that constant wheel speeds over it would drive: exact when the
speeds are constant between two feedback samples, second order otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from core.description import wrap_pi
from core.drives import WheelGeometry

INT32 = 1 << 32  # the drives' position actual value (0x6064) is an INTEGER32 that wraps


@dataclass(frozen=True)
class Pose2:
    x: float  # m
    y: float  # m
    heading: float  # rad, CCW, in (-pi, pi]

    def compose(self, local: Pose2) -> Pose2:
        """`local` (a pose in this pose's frame) in the frame this pose is given in."""
        c, s = math.cos(self.heading), math.sin(self.heading)
        return Pose2(self.x + c * local.x - s * local.y, self.y + s * local.x + c * local.y,
                     wrap_pi(self.heading + local.heading))


def arc(pose: Pose2, distance: float, turn: float) -> Pose2:
    """The pose after driving `distance` (m) along its heading while turning by `turn` (rad), on a circle."""
    if abs(turn) < 1e-9:  # the chord's series: sin(t/2)/(t/2) = 1 - t^2/24, exact to 1e-19 here
        chord = distance * (1.0 - turn * turn / 24.0)
    else:
        chord = 2.0 * distance / turn * math.sin(turn / 2.0)
    mid = pose.heading + turn / 2.0
    return Pose2(pose.x + chord * math.cos(mid), pose.y + chord * math.sin(mid), wrap_pi(pose.heading + turn))


def count_delta(new: int, old: int) -> int:
    """The signed INTEGER32 difference of two position readings, across a wrap."""
    d = (new - old) % INT32
    return d - INT32 if d >= INT32 // 2 else d


class WheelOdometry:
    """Integrates both drives' position feedback (motor increments, each drive's own sign)."""

    def __init__(self, geometry: WheelGeometry, signs: tuple[int, int] = (1, 1)) -> None:
        self.geometry = geometry
        self.signs = signs
        self.pose = Pose2(0.0, 0.0, 0.0)
        self.distance = 0.0  # m driven in total (either direction), for the localiser's drift model
        self._last: tuple[int, int] | None = None

    def update(self, left_position: int, right_position: int) -> Pose2:
        """A new pair of positions (raw 0x6064 values): the pose after the interval since the last pair."""
        if self._last is not None:
            g = self.geometry
            # the counts -> wheel radians scale is the same as counts/s -> wheel rad/s
            dl = self.signs[0] * g.wheel_rad_s(count_delta(left_position, self._last[0])) * g.wheel_radius
            dr = self.signs[1] * g.wheel_rad_s(count_delta(right_position, self._last[1])) * g.wheel_radius
            self.integrate(dl, dr)
        self._last = (left_position, right_position)
        return self.pose

    def integrate(self, left: float, right: float) -> Pose2:
        """Both wheels rolled `left` and `right` metres (forward positive) over one interval."""
        self.pose = arc(self.pose, (left + right) / 2.0, (right - left) / self.geometry.track_width)
        self.distance += abs(left + right) / 2.0
        return self.pose
