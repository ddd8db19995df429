"""The metrics' readers of the topics other helpers add (/truth/user, /truth/scene, the cycles'
`navigation`, the run's route metadata), to the contract's spec, on an MCAP file written by the project's
Recorder: a robot driven twice round Figure 13's points, the user out of view once at a corner and once on
a straight leg, the localiser 5 cm off. paper-test-2's and -3's verdicts from it."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from track_helpers import drive

from hil.recording.writer import Recorder
from hil.scenarios import evaluations, metrics, series
from hil.scenarios.track_geometry import cylinder_clearance, wall_clearance
from hil.verdict import Metric

TRACK = [(1.0, 1.5), (1.0, 4.5), (4.0, 4.5), (4.0, 1.5)]
# the nearest 1 m from the legs x = 1 and y = 1.5: 0.5 m from a 0.4 m footprint (the walls: 0.6 m)
CYLINDERS = [(2.0, 2.5, 0.1), (2.5, 3.0, 0.2)]
RADIUS = 0.4
SPEED = 0.5  # m/s: lap 1 (three legs, 9 m) 18 s, lap 2 (the way back and three legs, 12 m) 24 s
OFF = 0.05  # m: the localiser's error in x
PERIOD = 0.02


def by_name(ms: list[Metric]) -> dict[str, Metric]:
    return {m.name: m for m in ms}


def yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


@pytest.fixture(scope="module")
def track(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, np.ndarray]]:
    t, x, y, _ = drive(TRACK * 2, [SPEED] * 7, dt=PERIOD)
    yaw = np.unwrap(np.arctan2(np.gradient(y), np.gradient(x)))
    # out of view: 2 s round the second corner (1, 4.5), reached at 6 s, and 1 s on the second leg
    out = ((t >= 5.0) & (t < 7.0)) | ((t >= 9.0) & (t < 10.0))
    path = tmp_path_factory.mktemp("topics") / "paper-test-3-seed4.mcap"
    rec = Recorder(path)
    rec.metadata("run", {"scenario": "paper-test-3", "seed": "4", "mode": "lead",
                         "waypoints": json.dumps(TRACK), "laps": "2"})
    rec.json("/truth/scene", 0.0, {"room": [5.0, 6.0], "cylinders": [list(c) for c in CYLINDERS],
                                   "landmarks": [[1, 1.0, 1.5]], "start": [1.0, 1.5, math.pi / 2],
                                   "robot_radius": RADIUS})
    rec.json("/core/event", 0.0, {"event": "cycling", "first": 0.0, "period": PERIOD})
    for k, tk in enumerate(t):
        rec.pose(float(tk), "/truth/robot", "world", (x[k], y[k], 0.0), yaw_quat(float(yaw[k])))
        rec.json("/truth/user", float(tk), {"x": x[k], "y": y[k] - 0.8, "heading": yaw[k], "speed": SPEED,
                                            "distance": 0.8 + 0.02 * math.sin(tk), "in_view": not out[k],
                                            "grip": True, "torso": [x[k], y[k] - 0.8, 1.2]})
        estimate = None if k < 5 else {"x": x[k] + OFF, "y": y[k], "heading": yaw[k]}
        rec.json("/core/cycle", float(tk), {
            "k": k, "t": float(tk),
            "skeleton": None if out[k] else {"used": True},
            "outputs": {"o_s": 0.0, "o_t": 0.0, "o_d": None if out[k] else 0.81,
                        "reason": "no_skeleton" if out[k] else ""},
            "controller": {"p_e": 0.0, "h_e": 0.0, "hold": "no_skeleton" if out[k] else ""},
            "navigation": {"mode": "lead", "estimate": estimate, "waypoint": 0, "lap": 1, "done": False}})
    rec.finish()
    return path, {"t": t, "x": x, "y": y, "out": out}


def test_the_new_topics_read_as_the_contract_gives_them(track: tuple[Path, dict[str, np.ndarray]]) -> None:
    path, truth = track
    s = series.read(path)
    assert s.scene is not None and s.scene.room == (5.0, 6.0) and s.scene.robot_radius == RADIUS
    assert s.scene.cylinders == tuple(CYLINDERS)
    assert s.user is not None and len(s.user.t) == len(truth["t"])
    assert np.array_equal(s.user.in_view, ~truth["out"])
    assert s.run["mode"] == "lead" and s.seed == 4


def test_clearance_and_collision_from_the_scene(track: tuple[Path, dict[str, np.ndarray]]) -> None:
    path, truth = track
    ms = by_name(metrics.collision(series.read(path), 0.05))
    gap = np.minimum(cylinder_clearance(truth["x"], truth["y"], RADIUS, CYLINDERS),
                     wall_clearance(truth["x"], truth["y"], RADIUS, (5.0, 6.0)))
    assert ms["collisions"].value == 0 and ms["collisions"].passed
    assert ms["clearance_min"].value == pytest.approx(float(gap.min()))
    assert ms["clearance_min"].value == pytest.approx(1.0 - 0.1 - RADIUS)
    assert "cylinder" in ms["clearance_min"].note
    # a robot of 0.95 m radius clears the walls (1 m away) but not the small cylinder
    s = series.read(path)
    assert s.scene is not None
    fat = series.Series(s.path, False, s.run, s.robot, s.user, series.Scene(s.scene.room, s.scene.cylinders,
                                                                             0.95), s.cycles, s.events)
    hit = by_name(metrics.collision(fat, 0.05))
    assert hit["collisions"].passed is False and (hit["collisions"].value or 0) >= 1


def test_distance_localisation_and_the_skeleton_lost(track: tuple[Path, dict[str, np.ndarray]]) -> None:
    path, truth = track
    s = series.read(path)
    d = by_name(metrics.distance(s, (0.80, 0.05)))
    assert d["distance_mean"].value == pytest.approx(float(np.mean(0.8 + 0.02 * np.sin(truth["t"]))))
    assert d["distance_mean"].passed and d["o_d_mean"].value == pytest.approx(0.81)
    loc = by_name(metrics.localisation(s, 0.1, 0.3))
    assert loc["localisation_error_mean"].value == pytest.approx(OFF)
    assert loc["localisation_error_max"].value == pytest.approx(OFF) and loc["localisation_error_max"].passed
    lost = by_name(metrics.skeleton_lost(s))
    for prefix in ("out_of_view", "skeleton_lost"):
        assert lost[f"{prefix}_episodes"].value == 2
        assert lost[f"{prefix}_time"].value == pytest.approx(3.0, abs=2 * PERIOD)
        assert lost[f"{prefix}_longest"].value == pytest.approx(2.0, abs=2 * PERIOD)
        assert lost[f"{prefix}_at_turns"].value == 1  # the corner's, not the straight leg's
    g = by_name(metrics.gating(s))
    assert g["gated_no_skeleton"].value == pytest.approx(100.0 * truth["out"].mean())


def test_the_paper_tests_verdicts(track: tuple[Path, dict[str, np.ndarray]]) -> None:
    path, _ = track
    three = evaluations.paper_test_3(path)
    m = by_name(three.metrics)
    assert three.passed, [f for f in three.failed]
    assert m["waypoints_reached"].value == 8
    # each waypoint is reached 0.3 m before the robot is at it
    assert m["lap_1"].value == pytest.approx((9.0 - metrics.REACH) / SPEED, abs=PERIOD)
    assert m["lap_2"].value == pytest.approx(12.0 / SPEED, abs=PERIOD)
    assert [m[f"waypoint_{i}_at"].value is not None for i in range(1, 9)] == [True] * 8
    two = evaluations.paper_test_2(path)
    assert two.passed and by_name(two.metrics)["clearance_min"].passed
