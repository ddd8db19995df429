"""A recording with every topic /work/contract.md adds (the user's truth, the scene, the core's
navigation, the run's waypoints), written by the real Recorder, for the report's figures of what today's
rig does not record yet. Its track: the robot round paper test 2's corners at 0.5 m/s, the user 0.8 m
behind, the core's estimate a few cm off with a jump at each corner (a landmark change, Figure 13), and
the outputs gated for a second of bending at the waist and for half a second without a skeleton."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

from hil.recording.writer import Recorder
from pybullet_world.lab import CYLINDER_RADIUS, CYLINDERS, ROOM

CORNERS = [(1.0, 1.5), (1.0, 4.5), (4.0, 4.5), (4.0, 1.5)]
RATE, SPEED, BEHIND = 50.0, 0.5, 0.8  # Hz, m/s, m
BENT = (10.0, 11.0)  # s: the outputs gated (bent_waist)
LOST = (14.0, 14.5)  # s: the user out of the Kinect's view, the skeleton lost (no_skeleton)


def _track(seconds: float | None) -> list[tuple[float, float, float, int]]:
    """(x, y, heading, leg) at RATE along the corners."""
    out = []
    for leg, ((x0, y0), (x1, y1)) in enumerate(itertools.pairwise(CORNERS)):
        n = int(math.dist((x0, y0), (x1, y1)) / SPEED * RATE)
        h = math.atan2(y1 - y0, x1 - x0)
        out += [(x0 + (x1 - x0) * i / n, y0 + (y1 - y0) * i / n, h, leg) for i in range(n)]
    return out if seconds is None else out[: int(seconds * RATE)]


def write(path: Path, scenario: str = "walk", chunk_size: int = 256 << 10,
          seconds: float | None = None) -> int:
    """The recording (only its first `seconds`, if given); returns its number of cycles."""
    track = _track(seconds)
    with Recorder(path, chunk_size=chunk_size) as rec:
        rec.metadata("run", {"scenario": scenario, "seed": "3", "clock": "lockstep", "mode": "waypoints",
                             "waypoints": json.dumps(CORNERS), "laps": "1"})
        cylinders = [[x, y, CYLINDER_RADIUS] for x, y in CYLINDERS]
        rec.json("/truth/scene", 0.0, {"room": list(ROOM), "cylinders": cylinders,
                                       "landmarks": [[k + 1, 1.0 + k % 4, 1.5 + k // 4] for k in range(16)],
                                       "start": [*CORNERS[0], math.pi / 2], "robot_radius": 0.25,
                                       "user": {"height": 1.72, "handedness": "left"}})
        for k, (x, y, h, leg) in enumerate(track):
            t = k / RATE
            rec.pose(t, "/truth/robot", "world", (x, y, 0.0), (0.0, 0.0, math.sin(h / 2), math.cos(h / 2)))
            ux, uy = x - BEHIND * math.cos(h), y - BEHIND * math.sin(h)
            distance = BEHIND + 0.03 * math.sin(t)
            lost = LOST[0] <= t < LOST[1]
            rec.json("/truth/user", t, {"x": ux, "y": uy, "heading": h, "speed": SPEED, "distance": distance,
                                        "in_view": not lost, "grip": True, "torso": [ux, uy, 1.1]})
            bent = BENT[0] <= t < BENT[1]
            gated = bent or lost
            rec.json("/core/cycle", t, {
                "t": t, "k": k, "topic": "/core/cycle",
                "outputs": {"o_s": 0.0 if gated else 0.1, "o_t": 0.0 if gated else 0.05 * math.sin(t),
                            "o_d": math.nan if lost else distance + 0.01,
                            "reason": "bent_waist" if bent else "no_skeleton" if lost else ""},
                "geometry": {"d_sh": 0.3, "theta_e": 0.2, "theta_h": 0.1,
                             "theta_v": math.radians(60.0 if bent else 20.0)},
                "navigation": {"mode": "waypoints", "estimate": None if k < 10 else {
                    "x": x + 0.04 * (-1) ** leg, "y": y - 0.03 * leg, "heading": h}}})  # a jump per leg
    return len(track)
