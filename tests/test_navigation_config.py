"""The core configuration's [navigation] (mode, waypoints, laps) and the description's navigation
tables: errors name the file and the key; the rig writes [navigation] from its scenario and a replay
rebuilds it from the recording's metadata."""

from __future__ import annotations

from pathlib import Path

import pytest

from conftest import ROOT
from core import app_config, description
from core.config import ConfigError
from firmware_emulators.cia402 import EDS_PATH
from hil.core_config import navigation_table, to_toml
from hil.recording.reader import Recording
from hil.replay import replay_scenario
from hil.scenarios import SCENARIOS, evaluations, paper_test_2

EXAMPLE = (ROOT / "core" / "data" / "core.example.toml").read_text().replace("/opt/lead/lead_drive.eds",
                                                                           str(EDS_PATH))
NAVIGATION = EXAMPLE[EXAMPLE.index("[navigation]"):EXAMPLE.index("# Optional: where telemetry goes")]


def config(tmp_path: Path, navigation: str, robot: str | None = None) -> Path:
    text = EXAMPLE.replace(NAVIGATION, navigation + "\n")
    if robot is not None:
        (tmp_path / "robot.toml").write_text(robot)
        text = text.replace('description = "default"', 'description = "robot.toml"')
    path = tmp_path / "core.toml"
    path.write_text(text)
    return path


def test_the_default_mode_is_lead_and_the_example_says_so(tmp_path: Path) -> None:
    assert 'mode = "lead"' in NAVIGATION
    assert app_config.load(config(tmp_path, NAVIGATION)).mode == "lead"
    cfg = app_config.load(config(tmp_path, ""))
    assert (cfg.mode, cfg.course) == ("lead", None)
    assert cfg.navigation.vfh.enlarged == 0.5 and cfg.navigation.following.speed == 0.3


def test_waypoints_mode_reads_the_course(tmp_path: Path) -> None:
    table = '[navigation]\nmode = "waypoints"\nwaypoints = [[1, 2], [3.5, 4]]\nlaps = 3'
    cfg = app_config.load(config(tmp_path, table))
    assert cfg.mode == "waypoints" and cfg.course is not None
    assert (cfg.course.points, cfg.course.laps, cfg.course.reach_radius) == (((1.0, 2.0), (3.5, 4.0)), 3, 0.3)


@pytest.mark.parametrize(("navigation", "key", "problem"), [
    ('mode = "follow"', "navigation.mode", "'follow' is not one of lead, waypoints, stand"),
    ('mode = "waypoints"', "navigation.waypoints", "missing"),
    ('mode = "waypoints"\nwaypoints = []', "navigation.waypoints", "expected a list of [x, y] pairs"),
    ('mode = "waypoints"\nwaypoints = [[1, 2], [3]]', "navigation.waypoints", "point 1: expected [x, y]"),
    ('mode = "waypoints"\nwaypoints = [[1, "2"]]', "navigation.waypoints", "point 0: expected [x, y]"),
    ('mode = "waypoints"\nwaypoints = [[1, 2]]\nlaps = 0', "navigation.laps", "0 is outside 1..1000"),
    ('mode = "waypoints"\nwaypoints = [[1, 2]]\nlaps = 1.5', "navigation.laps", "expected an integer"),
    ('waypoints = [[1, 2]]', "navigation.waypoints", 'only for mode = "waypoints" (mode is "lead")'),
    ('mode = "stand"\nlaps = 2', "navigation.laps", 'only for mode = "waypoints" (mode is "stand")'),
    ('mode = "lead"\nspeed = 0.5', "navigation.speed", "unknown key"),
])
def test_navigation_errors_name_the_file_and_the_key(tmp_path: Path, navigation: str, key: str,
                                                     problem: str) -> None:
    path = config(tmp_path, "[navigation]\n" + navigation)
    with pytest.raises(ConfigError) as info:
        app_config.load(path)
    assert (info.value.file, info.value.key) == (str(path), key)
    assert info.value.problem.startswith(problem)


@pytest.mark.parametrize(("edit", "key"), [
    (("speed = 0.3", "speed = -0.3"), "waypoints.speed"),
    (("reach_radius = 0.3", "reach_radius = 0.3\nradius = 0.3"), "waypoints.radius"),
    (("gate = 16.27", "gate = nan"), "localisation.gate"),
    (("mu_target = 5.0", "mu_target = 3.0"), "vfh.mu_target"),
])
def test_the_descriptions_navigation_tables_are_checked_with_the_configuration(
        tmp_path: Path, edit: tuple[str, str], key: str) -> None:
    robot = description.DEFAULT_PATH.read_text()
    assert edit[0] in robot
    path = config(tmp_path, NAVIGATION, robot.replace(*edit))
    with pytest.raises(ConfigError) as info:
        app_config.load(path)
    assert (info.value.file, info.value.key) == (str(tmp_path / "robot.toml"), key)


def test_the_rig_writes_the_scenarios_navigation(tmp_path: Path) -> None:
    scenario = SCENARIOS["paper-test-2"]
    assert scenario is paper_test_2.SCENARIO and scenario.evaluate is evaluations.paper_test_2
    table = to_toml({"navigation": navigation_table(scenario)})
    cfg = app_config.load(config(tmp_path, table))
    assert cfg.mode == "waypoints" and cfg.course is not None
    assert (cfg.course.points, cfg.course.laps) == (paper_test_2.WAYPOINTS, 2)
    walk = to_toml({"navigation": navigation_table(SCENARIOS["walk"])})
    assert walk.strip() == '[navigation]\nmode = "lead"'  # no course outside the waypoints mode


def test_a_replay_gets_the_recorded_runs_navigation(tmp_path: Path) -> None:
    run = {"scenario": "paper-test-2", "mode": "waypoints", "waypoints": "[[1.0, 1.5], [1.0, 4.5]]",
           "laps": "2"}
    s = replay_scenario(Recording(tmp_path / "run.mcap", metadata={"run": run}))
    assert (s.mode, s.waypoints, s.laps) == ("waypoints", ((1.0, 1.5), (1.0, 4.5)), 2)
    older = replay_scenario(Recording(tmp_path / "old.mcap", metadata={"run": {"scenario": "walk"}}))
    assert (older.mode, older.waypoints, older.laps) == ("lead", (), 1)
