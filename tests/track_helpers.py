"""Generated tracks for the scenarios' metric tests."""

from __future__ import annotations

import math

import numpy as np


def drive(route: list[tuple[float, float]], speeds: list[float], dt: float = 0.02
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[float]]:
    """A robot going straight from each point of `route` to the next at its leg's speed: samples, and
    the time at which it is at each point."""
    t, x, y, at = [0.0], [route[0][0]], [route[0][1]], [0.0]
    for (ax, ay), (bx, by), v in zip(route, route[1:], speeds, strict=False):
        n = max(1, math.ceil(math.hypot(bx - ax, by - ay) / (v * dt)))
        for i in range(1, n + 1):
            t.append(t[-1] + dt)
            x.append(ax + (bx - ax) * i / n)
            y.append(ay + (by - ay) * i / n)
        at.append(t[-1])
    return np.array(t), np.array(x), np.array(y), at
