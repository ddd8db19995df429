"""The scenarios' metrics (hil.scenarios.metrics, .evaluations, .summary) on a real recording: a short
`lead-hil run walk` with the core attached, what today's recordings hold (no /truth/user, /truth/scene or
navigation yet: those metrics are None and say why), and the same recording cut short."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import lead_hil, project_env
from hil.scenarios import evaluations, metrics, series, walk
from hil.scenarios.summary import summary
from hil.verdict import Metric

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def walk_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("walk")
    res = subprocess.run(lead_hil("run", "walk", "--duration", "8", "--out", str(out)), env=project_env(),
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    return out / "walk-seed0.mcap"


@pytest.fixture(scope="module")
def walk_series(walk_run: Path) -> series.Series:
    return series.read(walk_run)


def by_name(ms: list[Metric]) -> dict[str, Metric]:
    return {m.name: m for m in ms}


def test_the_recording_reads_into_time_series(walk_series: series.Series) -> None:
    s = walk_series
    assert not s.cut_short and s.run["scenario"] == "walk" and s.seed == 0
    assert s.robot is not None and s.start is not None
    assert [c["k"] for c in s.cycles] == list(range(len(s.cycles))) and len(s.cycles) >= 395  # 8 s at 50 Hz
    assert math.isclose(s.cycles[0]["t"], s.start)  # the core's first cycle is the scenario's start
    assert np.all(np.diff(s.robot.t) > 0)
    assert math.isclose(float(s.robot.x[0]), 1.0, abs_tol=0.01) and math.isclose(float(s.robot.y[0]), 1.5,
                                                                                  abs_tol=0.01)
    assert s.joints is not None and s.joints[1].shape[1] == 8


def test_a_walk_recording_holds_the_user_the_scene_and_the_navigation(walk_series: series.Series) -> None:
    s = walk_series
    assert s.user is not None and s.scene is not None and len(s.scene.cylinders) == 4
    for m in (*metrics.distance(s)[:2], metrics.collision(s)[0], metrics.skeleton_lost(s)[0]):
        assert m.value is not None, m
    assert metrics.collision(s)[0].value == 0 and metrics.collision(s)[0].passed
    assert all("navigation" in c for c in s.cycles)


def test_the_cores_figures_from_its_cycles(walk_series: series.Series) -> None:
    s = walk_series
    d = by_name(metrics.distance(s))
    o_d = [c["outputs"]["o_d"] for c in s.cycles if c["outputs"]["o_d"] is not None]
    assert d["o_d_mean"].value == pytest.approx(float(np.mean(o_d)))
    assert 0.6 < float(d["o_d_mean"].value or 0) < 1.0  # the user follows about 0.8 m behind the base
    g = by_name(metrics.gating(s))
    shares = [m.value for m in g.values() if m.name == "live_share" or m.name.startswith("gated_")]
    assert sum(v for v in shares if v is not None) == pytest.approx(100.0)
    assert g["gated_not_started"].value == pytest.approx(100.0 * sum(
        c["outputs"]["reason"] == "not_started" for c in s.cycles) / len(s.cycles))
    assert (g["gated_not_started"].value or 0) > 0  # the start is pressed 0.5 s in
    lost = by_name(metrics.skeleton_lost(s))
    assert lost["skeleton_lost_episodes"].value == len(series_episodes(s))


def series_episodes(s: series.Series) -> list[tuple[int, int]]:
    """The core's lost-skeleton runs, counted over the cycles by hand."""
    runs, begin = [], None
    for c in s.cycles:
        lost = c["skeleton"] is None or not c["skeleton"]["used"]
        if lost and begin is None:
            begin = c["k"]
        elif not lost and begin is not None:
            runs.append((begin, c["k"]))
            begin = None
    return runs + ([(begin, s.cycles[-1]["k"])] if begin is not None else [])


def test_waypoints_are_timed_from_the_start_by_the_true_track(walk_series: series.Series) -> None:
    s = walk_series
    assert s.robot is not None and s.start is not None
    after = s.robot.t >= s.start
    end = (float(s.robot.x[after][-1]), float(s.robot.y[after][-1]))
    ms = by_name(metrics.waypoints(s, [end, (4.0, 4.5)], laps=1))
    assert ms["waypoints_reached"].value == 1 and ms["waypoints_reached"].passed is False
    at = ms["waypoint_1_at"].value
    assert at is not None and 0.0 < at <= float(s.robot.t[-1]) - s.start
    assert ms["waypoint_2_at"].value is None and ms["lap_1"].value is None
    home = by_name(metrics.waypoints(s, [(1.0, 1.5)], laps=1))  # where it stood at the start
    assert home["waypoint_1_at"].value == pytest.approx(0.0, abs=0.03) == home["lap_1"].value


def test_the_walks_verdict_and_its_summary(walk_run: Path) -> None:
    ev = walk.SCENARIO.evaluate(walk_run) if walk.SCENARIO.evaluate else None
    assert ev is not None and ev.scenario == "walk" and ev.passed
    live = by_name(ev.metrics)["live_share"]
    assert live.passed is True and (live.value or 0) >= evaluations.WALK_LIVE
    text = summary(ev)
    assert text.splitlines()[0] == "walk (seed 0): PASS"
    for m in ev.metrics:
        assert m.name in text
    assert max(len(line) for line in text.splitlines()) <= 120


def test_a_recording_cut_short_reads_up_to_its_cut(walk_run: Path, walk_series: series.Series,
                                                    tmp_path: Path) -> None:
    data = walk_run.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    s = series.read(cut)
    assert s.cut_short and s.run["scenario"] == "walk"
    assert 0 < len(s.cycles) < len(walk_series.cycles)
    assert s.cycles == walk_series.cycles[: len(s.cycles)]
    ev = evaluations.walk(cut)
    assert by_name(ev.metrics)["live_share"].value is not None
