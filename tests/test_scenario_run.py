"""hil.run.scenario_run's parts that need no run: the duration's precedence (the command line's, then the
scenario's, then the rig file's), the verdict's table, and how a result reads in an assertion."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from hil import rigfile
from hil.run import exit_codes
from hil.run.metrics_table import summary
from hil.run.scenario_run import RunResult, load_spec
from hil.scenarios import SCENARIOS
from hil.verdict import Evaluation, Metric

WALK = SCENARIOS["walk"]
EVALUATION = Evaluation("paper-test-3", 2, [
    Metric("distance_mean", 0.8312, "m", "0.80 +- 0.05 m", True),
    Metric("lap_2", 91.0, "s", "<= 80 s", False),
    Metric("gated", 12.5, "%"),
    Metric("clearance_min", None, "m", ">= 0.1 m", None, "no scan recorded"),
])


def test_the_duration_is_the_command_line_s_then_the_scenario_s_then_the_rig_file_s() -> None:
    file = rigfile.load().duration
    own = dataclasses.replace(WALK, duration=file + 5.0)
    assert WALK.duration is None and load_spec(WALK, rigfile.DEFAULT_PATH).duration == file
    assert load_spec(own, rigfile.DEFAULT_PATH).duration == file + 5.0
    assert load_spec(own, rigfile.DEFAULT_PATH, duration=1.5).duration == 1.5
    assert load_spec(own, rigfile.DEFAULT_PATH, seed=7).seed == 7


def test_the_table_has_every_metric_its_limit_and_what_failed() -> None:
    lines = summary(EVALUATION).splitlines()
    assert lines[0] == "paper-test-3, seed 2: FAILED (1 of 4)"
    assert lines[1].split() == ["metric", "value", "limit"]
    rows = {line.split()[0]: line for line in lines[2:]}
    assert list(rows) == ["distance_mean", "lap_2", "gated", "clearance_min"]
    assert rows["distance_mean"].split() == ["distance_mean", "0.8312", "m", "0.80", "+-", "0.05", "m",
                                             "pass"]
    assert rows["lap_2"].endswith("FAIL") and rows["gated"].split() == ["gated", "12.5", "%"]
    assert rows["clearance_min"].split()[:2] == ["clearance_min", "-"]
    value, limit = lines[1].index("value"), lines[1].index("limit")  # columns, aligned under their heads
    assert rows["lap_2"][value:].startswith("91 s") and rows["lap_2"][limit:].startswith("<= 80 s")
    passed = dataclasses.replace(EVALUATION, metrics=EVALUATION.metrics[:1])
    assert summary(passed).splitlines()[0] == "paper-test-3, seed 2: PASSED"


def test_a_result_says_in_one_line_what_failed() -> None:
    r = RunResult("paper-test-3", 2, Path("/runs/paper-test-3-seed2.mcap"), exit_codes.FAILED,
                  evaluation=EVALUATION, problems=["paper-test-3 failed its verdict: lap_2"])
    assert not r.passed
    assert repr(r) == ("<RunResult paper-test-3 seed 2: exit status 1, verdict failed: lap_2, "
                       "/runs/paper-test-3-seed2.mcap; paper-test-3 failed its verdict: lap_2>")
