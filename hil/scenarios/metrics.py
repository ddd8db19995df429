"""The metrics of issue 14, each computed from a recording's time series (hil.scenarios.series) and
reported as a hil.verdict.Metric; the limits are the scenarios' (hil.scenarios.evaluations). A metric
whose topic the recording lacks is None with a note naming the topic. docs/scenarios.md says how each
one is computed."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from core import description
from hil.scenarios.series import Series
from hil.scenarios.track_geometry import (
    Episode,
    cylinder_clearance,
    episodes,
    lap_times,
    mark_turning,
    reached_in_order,
    wall_clearance,
    yaw_rate,
)
from hil.verdict import Metric

REACH = 0.3  # m: a waypoint is reached when the robot's true position comes this close (issue 14)
TURN_RATE = 0.3  # rad/s: the robot turns while |yaw rate| exceeds this (walk's arc: 0.35 rad/s)
LIVE = ""  # outputs.reason when O_S and O_T are live (core.outputs.Reason.LIVE)

Judge = Callable[[float], bool]


def judged(name: str, value: float | None, unit: str, limit: str = "", judge: Judge | None = None,
           note: str = "") -> Metric:
    """A metric, judged by `judge` when it has a value (not judged when there is none or no judge)."""
    passed = None if value is None or judge is None else bool(judge(value))
    return Metric(name, value, unit, limit, passed, note)


def absent(name: str, unit: str, topic: str, limit: str = "") -> Metric:
    """A metric the recording holds nothing for: None, not judged, the note naming the missing topic."""
    return Metric(name, None, unit, limit, None, f"not judged: no {topic} in this recording")


# -- the track ----------------------------------------------------------------------------------------
def waypoints(s: Series, targets: Sequence[tuple[float, float]], laps: int,
              lap_limits: Sequence[tuple[str, Judge | None]] = ()) -> list[Metric]:
    """How many of the laps' waypoints the robot reached in order (within REACH, by truth), the time of
    each from the start, and each lap's time (`lap_limits[i]`: lap i+1's limit text and judge)."""
    route = list(targets) * laps
    n = len(route)
    if s.robot is None or s.start is None:
        return [absent("waypoints_reached", "", "/truth/robot", f"= {n} in order")]
    r, after = s.robot, s.robot.t >= s.start  # from the scenario's start
    times = reached_in_order(r.t[after], r.x[after], r.y[after], route, REACH)
    count = sum(t is not None for t in times)
    out = [judged("waypoints_reached", count, "", f"= {n} in order", lambda c: c == n,
                  f"within {REACH} m of each, by /truth/robot")]
    for i, ((wx, wy), t) in enumerate(zip(route, times, strict=True)):
        out.append(Metric(f"waypoint_{i + 1}_at", None if t is None else t - s.start, "s",
                          note=f"({wx:g}, {wy:g}), lap {i // len(targets) + 1}" +
                          ("" if t is not None else ": not reached")))
    for i, lap in enumerate(lap_times(times, len(targets), s.start)):
        limit, judge = lap_limits[i] if i < len(lap_limits) else ("", None)
        if lap is None:
            out.append(Metric(f"lap_{i + 1}", None, "s", limit, False if limit else None, "not completed"))
        else:
            out.append(judged(f"lap_{i + 1}", lap, "s", limit, judge))
    return out


def robot_radius(s: Series) -> tuple[float, str]:
    """The footprint's radius: /truth/scene's robot_radius, else robot.toml's base diameter / 2."""
    if s.scene is not None and s.scene.robot_radius is not None:
        return s.scene.robot_radius, "/truth/scene robot_radius"
    return description.load().base.diameter / 2.0, "robot.toml base diameter / 2"


def collision(s: Series, clearance_limit: float | None = None) -> list[Metric]:
    """Samples of /truth/robot at which the footprint overlaps a cylinder or a wall, and the minimum
    clearance over the run (to the cylinders and the walls)."""
    if s.robot is None:
        return [absent("collisions", "", "/truth/robot", "= 0")]
    if s.scene is None:
        return [absent("collisions", "", "/truth/scene", "= 0"),
                absent("clearance_min", "m", "/truth/scene",
                       "" if clearance_limit is None else f">= {clearance_limit:g} m")]
    radius, source = robot_radius(s)
    r = s.robot
    cyl = cylinder_clearance(r.x, r.y, radius, s.scene.cylinders)
    wall = wall_clearance(r.x, r.y, radius, s.scene.room)
    gap = np.minimum(cyl, wall)
    hits = episodes(r.t, gap < 0.0)
    where = "a cylinder" if float(cyl.min(initial=np.inf)) <= float(wall.min()) else "a wall"
    limit = "" if clearance_limit is None else f">= {clearance_limit:g} m"
    return [
        judged("collisions", len(hits), "", "= 0", lambda c: c == 0,
               f"footprint radius {radius:g} m ({source}) against cylinders and walls"),
        judged("clearance_min", float(gap.min()), "m", limit,
               None if clearance_limit is None else (lambda g: g >= clearance_limit),
               f"to {where} at {float(r.t[int(gap.argmin())]) - (s.start or 0.0):.1f} s"),
    ]


# -- the user -------------------------------------------------------------------------------------------
def _cycle_values(s: Series, get: Callable[[dict[str, Any]], Any]) -> np.ndarray:
    return np.array([math.nan if (v := get(c)) is None else float(v) for c in s.cycles], dtype=float)


def distance(s: Series, mean_limit: tuple[float, float] | None = None) -> list[Metric]:
    """Mean and std of the true user-robot distance (/truth/user `distance`, eq. 21 on the true joints)
    and of the core's O_D beside them; `mean_limit` (target, tolerance) judges the true mean."""
    limit, judge = "", None
    if mean_limit is not None:
        target, tol = mean_limit
        limit, judge = f"{target:.2f} +- {tol:.2f} m", (lambda m: abs(m - target) <= tol)
    out: list[Metric] = []
    if s.user is None:
        out += [absent("distance_mean", "m", "/truth/user", limit),
                absent("distance_std", "m", "/truth/user")]
    else:
        after = s.user.t >= (s.start or -math.inf)
        d = s.user.distance[after & ~np.isnan(s.user.distance)]
        out += [judged("distance_mean", float(d.mean()) if d.size else None, "m", limit, judge,
                       "/truth/user distance, from the start" if d.size else "no distance recorded"),
                Metric("distance_std", float(d.std()) if d.size else None, "m")]
    o_d = _cycle_values(s, lambda c: c["outputs"]["o_d"])
    o_d = o_d[~np.isnan(o_d)]
    note = "the core's O_D (eq. 21 on its skeleton)" if o_d.size else "no cycle had a skeleton"
    out += [Metric("o_d_mean", float(o_d.mean()) if o_d.size else None, "m", note=note),
            Metric("o_d_std", float(o_d.std()) if o_d.size else None, "m", note=note)]
    return out


def gating(s: Series) -> list[Metric]:
    """The share of cycles whose outputs were live, gated for each reason, and held by the controller."""
    n = len(s.cycles)
    if not n:
        return [absent("live_share", "%", "/core/cycle")]
    reasons = Counter(c["outputs"]["reason"] for c in s.cycles)
    out = [Metric("live_share", 100.0 * reasons.pop(LIVE, 0) / n, "%", note=f"of {n} cycles")]
    out += [Metric(f"gated_{r}", 100.0 * k / n, "%") for r, k in sorted(reasons.items())]
    held = sum(bool(c["controller"]["hold"]) for c in s.cycles)
    out.append(Metric("hold_share", 100.0 * held / n, "%", note="controller.hold"))
    return out


# -- the core's own view --------------------------------------------------------------------------------
def localisation(s: Series, mean_limit: float | None = None, max_limit: float | None = None) -> list[Metric]:
    """The core's localisation error: /core/cycle navigation.estimate against /truth/robot at the cycle's
    time (position, m), over the cycles that had an estimate."""
    lim_mean = "" if mean_limit is None else f"<= {mean_limit:g} m"
    lim_max = "" if max_limit is None else f"<= {max_limit:g} m"
    if s.robot is None:
        return [absent("localisation_error_mean", "m", "/truth/robot", lim_mean)]
    nav = [(c["t"], c["navigation"]["estimate"]) for c in s.cycles if c.get("navigation") is not None]
    if not nav:
        return [absent("localisation_error_mean", "m", "/core/cycle navigation", lim_mean),
                absent("localisation_error_max", "m", "/core/cycle navigation", lim_max)]
    fixes = [(t, e) for t, e in nav if e is not None]
    if not fixes:
        return [Metric("localisation_error_mean", None, "m", lim_mean, False if lim_mean else None,
                       "the core never had a pose estimate")]
    t = np.array([f[0] for f in fixes])
    r = s.robot
    err = np.hypot(np.array([e["x"] for _, e in fixes]) - np.interp(t, r.t, r.x),
                   np.array([e["y"] for _, e in fixes]) - np.interp(t, r.t, r.y))
    note = f"{len(fixes)} of {len(nav)} cycles had an estimate"
    return [judged("localisation_error_mean", float(err.mean()), "m", lim_mean,
                   None if mean_limit is None else (lambda e: e <= mean_limit), note),
            judged("localisation_error_max", float(err.max()), "m", lim_max,
                   None if max_limit is None else (lambda e: e <= max_limit),
                   f"at {float(t[int(err.argmax())]) - (s.start or 0.0):.1f} s")]


def _lost_metrics(prefix: str, found: list[Episode], note: str) -> list[Metric]:
    durations = [e.duration for e in found]
    turning = [e for e in found if e.turning]
    return [Metric(f"{prefix}_episodes", len(found), "", note=note),
            Metric(f"{prefix}_time", float(sum(durations)), "s"),
            Metric(f"{prefix}_longest", max(durations, default=0.0), "s"),
            Metric(f"{prefix}_at_turns", len(turning), "",
                   note=f"episodes with |yaw rate| > {TURN_RATE:g} rad/s inside them")]


def skeleton_lost(s: Series) -> list[Metric]:
    """Episodes in which the user is out of the Kinect's view (/truth/user in_view false) and in which
    the core's cycles used no skeleton: how many, how long, and how many while the robot turns."""
    if s.robot is None:
        return [absent("skeleton_lost_episodes", "", "/truth/robot")]
    r = s.robot
    rate = yaw_rate(r.t, r.yaw)
    start = s.start if s.start is not None else -math.inf
    out: list[Metric] = []
    if s.user is None:
        out.append(absent("out_of_view_episodes", "", "/truth/user"))
    else:
        after = s.user.t >= start
        found = episodes(s.user.t[after], ~s.user.in_view[after])
        out += _lost_metrics("out_of_view", mark_turning(found, r.t, rate, TURN_RATE),
                             "/truth/user in_view false")
    if not s.cycles:
        out.append(absent("skeleton_lost_episodes", "", "/core/cycle"))
    else:
        t = np.array([c["t"] for c in s.cycles], dtype=float)
        lost = np.array([c["skeleton"] is None or not c["skeleton"]["used"] for c in s.cycles])
        found = episodes(t, lost)
        out += _lost_metrics("skeleton_lost", mark_turning(found, r.t, rate, TURN_RATE),
                             "cycles whose skeleton the core did not use")
    return out
