"""What the core did about each fault of a run, from its recording: the reaction seen (the first hold
the fault brought, or a drive's fault), the time to react, the robot's speed when the fault began and
the distance it went from then until it stood (from the world's truth), and when motion was allowed
again after the fault ended. hil/faults/safety.py judges them against docs/safety.md."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hil.scenarios.series import RobotTrack, Series

STANDING = 0.02  # m/s: the robot stands below this true speed...
STANDING_FOR = 0.2  # s: ...for this long (a slow creep is not a stop)


@dataclass(frozen=True)
class Reaction:
    kind: str
    target: str
    params: dict[str, Any]
    start: float  # s, rig time the fault took effect
    end: float  # s, rig time it ended (= start for an event)
    speed: float  # m/s, the robot's true speed at the start
    peak: float  # m/s, its highest true speed from the start to the reaction (the start's, without one)
    reaction: str  # the hold it brought ("stream_lost:imu", "drives_not_enabled", ...); "" none
    react_s: float | None  # s from the start to the first cycle with that hold (None: no reaction)
    stop_distance: float | None  # m the robot went from the start until it stood (None: it never did)
    resumed_s: float | None  # s from the end to the first cycle free to move (None: never)
    held_before: str  # the hold in force when the fault began ("" the robot was free to move)

    def row(self) -> dict[str, Any]:
        return {"kind": self.kind, "target": self.target, "start": self.start, "speed": self.speed,
                "reaction": self.reaction or "none", "react_s": self.react_s,
                "stop_distance": self.stop_distance, "resumed_s": self.resumed_s}


def _speed(robot: RobotTrack) -> np.ndarray:
    if len(robot.t) < 2:
        return np.zeros(len(robot.t))
    return np.hypot(np.gradient(robot.x, robot.t), np.gradient(robot.y, robot.t))


def _hold(c: dict[str, Any]) -> str:
    return str(c["controller"]["hold"])


def _stop(robot: RobotTrack, speed: np.ndarray, t0: float) -> float | None:
    """m of the robot's true path from t0 until it first stood for STANDING_FOR s."""
    after = np.flatnonzero(robot.t >= t0)
    if not after.size:
        return None
    i0 = int(after[0])
    slow = speed[i0:] < STANDING
    for j in np.flatnonzero(slow):
        k = i0 + int(j)
        stood = robot.t[k:] < robot.t[k] + STANDING_FOR
        if np.all(slow[j: j + int(stood.sum())]) and robot.t[-1] >= robot.t[k] + STANDING_FOR:
            return float(np.sum(np.hypot(np.diff(robot.x[i0:k + 1]), np.diff(robot.y[i0:k + 1]))))
    return None


def reactions(s: Series) -> list[Reaction]:
    """One per fault that started in the run, in the order they started."""
    if s.robot is None:
        return []
    speed = _speed(s.robot)
    cycles = [c for c in s.cycles if "t" in c]
    ends = {(e["kind"], e["target"], e["start"]): e["t"] for e in s.faults if e["edge"] == "end"}
    out = []
    for e in (e for e in s.faults if e["edge"] == "start"):
        t0 = float(e["t"])
        before = [c for c in cycles if c["t"] < t0]
        held_before = _hold(before[-1]) if before else "not_cycling"
        after = [c for c in cycles if c["t"] >= t0]
        first = next((c for c in after if _hold(c) and _hold(c) != held_before), None)
        end = float(ends.get((e["kind"], e["target"], e["start"]), t0))
        free = next((c for c in after if c["t"] >= end and not _hold(c)), None)
        i = min(int(np.searchsorted(s.robot.t, t0)), len(speed) - 1)
        j = i if first is None else max(i, min(int(np.searchsorted(s.robot.t, first["t"])), len(speed) - 1))
        out.append(Reaction(e["kind"], e["target"], dict(e.get("params", {})), t0, end, float(speed[i]),
                            float(speed[i:j + 1].max()),
                            "" if first is None else _hold(first),
                            None if first is None else float(first["t"]) - t0,
                            _stop(s.robot, speed, t0), None if free is None else float(free["t"]) - end,
                            held_before))
    return out
