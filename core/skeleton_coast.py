"""The user's skeleton carried on the hand while the Kinect has lost it (the paper's failure: at turns the
user leaves the Kinect's field of view, and the robot stops each time).

The user never lets go of the handle while leading, so their upper body stays where it was relative to
the hand. Decision: for at most `max_coast` s after the last skeleton the Kinect gave, the core uses that
skeleton moved with the hand's horizontal motion in the base frame (the linkage and IMU still measure
the hand), flagged as carried in the telemetry. Heights stay as seen (a user bending meanwhile is not
followed). Past `max_coast`, or without a hand estimate, there is no skeleton: the outputs gate as
before (`no_skeleton`). The shoulders' orientation is not followed either, so O_T drifts with the user's
turn; the bound keeps that short (docs/safety.md measures the turns before and after)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from core.outputs import Skeleton
from core.rotations import Vec3


@dataclass(frozen=True, slots=True)
class Seen:
    t: float  # core time of the skeleton's frame
    skeleton: Skeleton
    hand: Vec3  # the hand's estimate then


def _moved(p: Vec3, dx: float, dy: float) -> Vec3:
    return (p[0] + dx, p[1] + dy, p[2])


class SkeletonCoast:
    def __init__(self, max_coast: float) -> None:
        if not max_coast >= 0.0:
            raise ValueError("the coast must be a time >= 0")
        self.max_coast = max_coast
        self.last: Seen | None = None

    def seen(self, t: float, skeleton: Skeleton, hand: Vec3 | None) -> None:
        """A skeleton from the Kinect (and the hand then, if there was an estimate)."""
        self.last = None if hand is None else Seen(t, skeleton, hand)

    def carried(self, t: float, hand: Vec3 | None) -> Skeleton | None:
        """The last skeleton moved with the hand since, while within `max_coast` of it; else None."""
        last = self.last
        if last is None or hand is None or not all(math.isfinite(v) for v in hand):
            return None
        if not 0.0 <= t - last.t <= self.max_coast:
            return None
        dx, dy = hand[0] - last.hand[0], hand[1] - last.hand[1]
        s = last.skeleton
        return Skeleton(_moved(s.left_shoulder, dx, dy), _moved(s.right_shoulder, dx, dy),
                        _moved(s.torso, dx, dy))
