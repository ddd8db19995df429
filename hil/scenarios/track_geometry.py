"""The pure geometry of a run's track: the footprint's clearance from cylinders and walls, waypoints
reached in order, laps, and the episodes in which a condition holds. Arrays of samples in, numbers out."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def cylinder_clearance(x: FloatArray, y: FloatArray, radius: float,
                       cylinders: Sequence[tuple[float, float, float]]) -> FloatArray:
    """Per sample, the gap between a disc of `radius` at (x, y) and the nearest cylinder (inf: none);
    negative when they overlap."""
    gap = np.full(np.shape(x), np.inf)
    for cx, cy, r in cylinders:
        gap = np.minimum(gap, np.hypot(x - cx, y - cy) - r - radius)
    return gap


def wall_clearance(x: FloatArray, y: FloatArray, radius: float, room: tuple[float, float]) -> FloatArray:
    """Per sample, the gap between the disc and the nearest wall of the room [0, w] x [0, h]."""
    w, h = room
    return np.minimum(np.minimum(x, w - x), np.minimum(y, h - y)) - radius


def reached_in_order(t: FloatArray, x: FloatArray, y: FloatArray, targets: Sequence[tuple[float, float]],
                     reach: float) -> list[float | None]:
    """The time at which each target is first within `reach`, each looked for only after the one
    before it was reached; None for a target not reached (and for every one after it)."""
    times: list[float | None] = []
    i = 0
    for tx, ty in targets:
        inside = np.flatnonzero(np.hypot(x[i:] - tx, y[i:] - ty) <= reach)
        if not inside.size:
            return times + [None] * (len(targets) - len(times))
        i += int(inside[0])
        times.append(float(t[i]))
    return times


def lap_times(reached: Sequence[float | None], per_lap: int, start: float) -> list[float | None]:
    """A lap ends when its last waypoint is reached; the first starts at `start`, each next one where
    the one before it ended. None for a lap not completed."""
    laps: list[float | None] = []
    begin = start
    for end in reached[per_lap - 1::per_lap] if per_lap > 0 else []:
        if end is None:
            laps.append(None)
            continue
        laps.append(end - begin)
        begin = end
    return laps


@dataclass(frozen=True)
class Episode:
    start: float  # the first sample at which the condition holds
    end: float  # the first sample after it at which it no longer does (the last sample, if never)
    turning: bool = False  # |yaw rate| above the threshold somewhere inside it

    @property
    def duration(self) -> float:
        return self.end - self.start


def episodes(t: FloatArray, on: BoolArray) -> list[Episode]:
    """The runs of consecutive samples in which `on` holds, in time order."""
    if not len(t):
        return []
    edges = np.diff(np.concatenate(([False], on, [False])).astype(np.int8))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    last = len(t) - 1
    return [Episode(float(t[a]), float(t[min(int(b), last)])) for a, b in zip(starts, stops, strict=True)]


def yaw_rate(t: FloatArray, yaw: FloatArray) -> FloatArray:
    """d(yaw)/dt of an unwrapped yaw, by central differences (one-sided at the ends)."""
    if len(t) < 2:
        return np.zeros(len(t))
    return np.gradient(yaw, t)


def mark_turning(found: Sequence[Episode], t: FloatArray, rate: FloatArray,
                 threshold: float) -> list[Episode]:
    """Each episode with `turning` set if |rate| exceeds `threshold` at a sample in [start, end)."""
    out = []
    for e in found:
        inside = (t >= e.start) & ((t < e.end) | (t == e.start))
        out.append(Episode(e.start, e.end, bool(np.any(np.abs(rate[inside]) > threshold))))
    return out
