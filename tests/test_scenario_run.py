"""hil.run.scenario_run's parts that need no run: the duration's precedence (the command line's, then the
scenario's, then the rig file's), the verdict's table, and how a result reads in an assertion."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from hil import rigfile
from hil.run import exit_codes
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


def test_a_result_says_in_one_line_what_failed() -> None:
    r = RunResult("paper-test-3", 2, Path("/runs/paper-test-3-seed2.mcap"), exit_codes.FAILED,
                  evaluation=EVALUATION, problems=["paper-test-3 failed its verdict: lap_2"])
    assert not r.passed
    assert repr(r) == ("<RunResult paper-test-3 seed 2: exit status 1, verdict failed: lap_2, "
                       "/runs/paper-test-3-seed2.mcap; paper-test-3 failed its verdict: lap_2>")
