"""Each scenario's verdict (hil.verdict.Evaluation) from its finished recording: the metrics of
hil.scenarios.metrics with issue 14's limits. docs/scenarios.md lists them and says why each limit.

paper-test-1's also writes the test's CSV and figure beside the recording (RUN.csv, RUN.png)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hil.scenarios import metrics, paper_test1_files
from hil.scenarios.metrics import LIVE, judged
from hil.scenarios.series import Series, read
from hil.verdict import Evaluation, Metric

TRACK = ((1.0, 1.5), (1.0, 4.5), (4.0, 4.5), (4.0, 1.5))  # Figure 13's waypoints, world m
LAPS = 2
CLEARANCE = 0.05  # m: half VFH+'s safety distance (core/data/navigation.toml d_s = 0.1 m)
LOCALISATION_MEAN, LOCALISATION_MAX = 0.10, 0.30  # m: inside the waypoints' 0.3 m reach
LAP_LIMITS = (120.0, 80.0)  # s: the paper's test 3, first and second lap
DISTANCE = (0.80, 0.05)  # m: the paper's test 3 (it measured 0.8101 m)
WALK_LIVE = 50.0  # %: a walk in which the user steers is live most of the time...
WALK_JUDGED = 250  # ...judged from 5 s of cycles on (the start press and the first steps come first)
STILL = 0.05  # m: "stand": the robot held still


def _route(s: Series) -> tuple[Sequence[tuple[float, float]], int]:
    """The waypoints and laps the run's metadata records (helper "navcore"), else Figure 13's track."""
    if "waypoints" in s.run:
        points = [(float(x), float(y)) for x, y in json.loads(s.run["waypoints"])]
        return points, int(s.run.get("laps", "1"))
    return TRACK, LAPS


def _outputs(c: dict[str, Any]) -> tuple[float, float, str]:
    o = c["outputs"]
    return float(o["o_s"]), float(o["o_t"]), str(o["reason"])


# -- paper-test-1 ------------------------------------------------------------------------------------
def _ticks(s: Series, first: int, last: int) -> list[dict[str, Any]]:
    """The cycles k in [first, last)."""
    return [c for c in s.cycles if first <= c["k"] < last]


def _theta_v_deg(cycles: Sequence[dict[str, Any]]) -> float | None:
    values = [c["geometry"]["theta_v"] for c in cycles if c["geometry"] is not None]
    return math.degrees(max(values)) if values else None


def _still(s: Series) -> Metric:
    """How far the robot moved; judged only when the recording says the core stood ("stand")."""
    if s.robot is None:
        return metrics.absent("robot_moved", "m", "/truth/robot")
    r = s.robot
    moved = float(np.hypot(r.x - r.x[0], r.y - r.y[0]).max())
    if s.run.get("mode") != "stand":
        return Metric("robot_moved", moved, "m", f"<= {STILL:g} m", None,
                      f"not judged: the core's mode was {s.run.get('mode', 'not recorded')}, not stand")
    return judged("robot_moved", moved, "m", f"<= {STILL:g} m", lambda m: m <= STILL)


@dataclass(frozen=True)
class Test1Timeline:
    """Where paper-test-1's script (hil.scenarios.paper_test_1) does what, in ticks (the core's cycles k)."""

    bend: tuple[int, int]  # theta_V past its limit
    upright: tuple[int, int]  # the user upright, steering
    # Figure 5's motions: (name, first tick, last tick, output "o_s" | "o_t", the sign it should have)
    motions: tuple[tuple[str, int, int, str, int], ...] = ()


def _motion(s: Series, name: str, first: int, last: int, output: str, sign: int) -> Metric:
    """The mean of an output over a motion's ticks: reported with the sign Figure 5 gives it."""
    values = [c["outputs"][output] for c in _ticks(s, first, last)]
    unit = "m" if output == "o_s" else "rad"
    return Metric(f"{name}_{output}", sum(values) / len(values) if values else None, unit,
                  note=f"ticks {first}-{last}, mean; Figure 5: {'> 0' if sign > 0 else '< 0'}")


def paper_test_1_metrics(s: Series, timeline: Test1Timeline) -> list[Metric]:
    n = len(s.cycles)
    if not n:
        return [metrics.absent("cycles", "", "/core/cycle", "> 0")]
    gated = [c for c in s.cycles if _outputs(c)[2] != LIVE]
    leaks = [c["k"] for c in gated if _outputs(c)[:2] != (0.0, 0.0)]
    tracked = [c for c in s.cycles if c["skeleton"] is not None and c["skeleton"]["used"]]
    no_o_d = [c["k"] for c in tracked if c["outputs"]["o_d"] is None]
    b0, b1 = timeline.bend
    u0, u1 = timeline.upright
    inner = _ticks(s, b0 + 10, b1 - 10)
    bent = sum(_outputs(c)[2] == "bent_waist" for c in inner)
    out = [
        judged("gated_outputs_not_zero", len(leaks), "", "= 0", lambda v: v == 0,
               f"of {len(gated)} gated cycles" + (f"; first at tick {leaks[0]}" if leaks else "")),
        judged("o_d_missing", len(no_o_d), "", "= 0", lambda v: v == 0,
               f"of {len(tracked)} cycles with a tracked skeleton"),
        judged("bend_gated", 100.0 * bent / len(inner) if inner else None, "%", "= 100 %",
               lambda v: v == 100.0, f"ticks {b0 + 10}-{b1 - 10}: reason bent_waist"),
        judged("theta_v_bent_max", _theta_v_deg(_ticks(s, b0, b1)), "deg", "> 45 deg", lambda v: v > 45.0,
               f"ticks {b0}-{b1}"),
        judged("theta_v_upright_max", _theta_v_deg(_ticks(s, u0, u1)), "deg", "< 45 deg",
               lambda v: v < 45.0, f"ticks {u0}-{u1}, the user upright"),
        judged("hand_below_torso_share", 100.0 * sum(_outputs(c)[2] == "hand_below_torso"
                                                     for c in s.cycles) / n, "%", "> 0 %", lambda v: v > 0.0,
               "the hand below the torso's height gates the outputs"),
        _still(s),
        *(_motion(s, *m) for m in timeline.motions),
    ]
    return out + metrics.gating(s) + metrics.distance(s)


def write_paper_test_1_files(s: Series) -> tuple[Path, Path]:
    """RUN.csv and RUN.png beside the recording: the columns and figure of `lead-hil paper-test1`."""
    csv, png = s.path.with_suffix(".csv"), s.path.with_suffix(".png")
    rows = paper_test1_files.rows_from_recording(s)
    paper_test1_files.write_csv(csv, rows)
    paper_test1_files.plot(png, rows, paper_test1_files.true_hand_from_recording(s),
                           f"Paper test 1 on the rig: the core's telemetry ({s.path.name})")
    return csv, png


def paper_test_1(mcap: Path, timeline: Test1Timeline) -> Evaluation:
    s = read(mcap)
    ms = paper_test_1_metrics(s, timeline)
    if s.cycles:
        csv, png = write_paper_test_1_files(s)
        ms.append(Metric("files", None, "", note=f"{csv.name}, {png.name} beside the recording"))
    return Evaluation("paper-test-1", s.seed, ms)


# -- paper-test-2, paper-test-3, walk ----------------------------------------------------------------
def paper_test_2(mcap: Path) -> Evaluation:
    s = read(mcap)
    route, laps = _route(s)
    return Evaluation("paper-test-2", s.seed, [
        *metrics.waypoints(s, route, laps),
        *metrics.collision(s, CLEARANCE),
        *metrics.localisation(s, LOCALISATION_MEAN, LOCALISATION_MAX),
        *metrics.gating(s),
    ])


def paper_test_3(mcap: Path) -> Evaluation:
    s = read(mcap)
    route, laps = _route(s)
    lap_limits = [(f"<= {v:g} s", (lambda lap, v=v: lap <= v)) for v in LAP_LIMITS]
    return Evaluation("paper-test-3", s.seed, [
        *metrics.waypoints(s, route, laps, lap_limits),
        *metrics.distance(s, DISTANCE),
        *metrics.collision(s),
        *metrics.skeleton_lost(s),
        *metrics.gating(s),
        *metrics.localisation(s),
    ])


def walk(mcap: Path) -> Evaluation:
    s = read(mcap)
    live, *gated = metrics.gating(s)  # live_share first
    return Evaluation("walk", s.seed, [
        *metrics.collision(s),
        judged("live_share", live.value, "%", f">= {WALK_LIVE:g} %",
               (lambda v: v >= WALK_LIVE) if len(s.cycles) >= WALK_JUDGED else None,
               live.note if len(s.cycles) >= WALK_JUDGED else f"not judged: {len(s.cycles)} cycles"),
        *gated,
        *metrics.distance(s),
        *metrics.skeleton_lost(s),
    ])
