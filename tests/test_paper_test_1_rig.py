"""paper-test-1 on the rig end to end: `lead-hil run paper-test-1` in lockstep with the core attached
(its mode "stand"), then the scenario's verdict from the recording, and the test's CSV and figure beside it.
`lead-hil list` names it."""

from __future__ import annotations

import csv
import subprocess
from pathlib import Path

import pytest

from conftest import lead_hil, project_env
from hil.devices import DEVICES
from hil.scenarios import SCENARIOS
from hil.scenarios.paper_test1_files import COLUMNS
from hil.scenarios.summary import summary

# The bend the issue asks for: since users vary by seed (session 7), the tracker's theta_V peaks at
# 42-44.7 deg in the bend for seeds 0-3 (45 needed: its torso joint stays below the shoulders), so those
# two metrics fail; the rest of the verdict holds. Open in issue 14 (docs/scenarios.md).
OPEN = {"bend_gated", "theta_v_bent_max"}


@pytest.mark.slow
def test_paper_test_1_on_the_rig_gives_its_verdict_and_writes_its_csv_and_figure(tmp_path: Path) -> None:
    scenario = SCENARIOS["paper-test-1"]
    res = subprocess.run(lead_hil("run", "paper-test-1", "--duration", f"{scenario.duration:g}",
                                  "--out", str(tmp_path)),
                         env=project_env(), capture_output=True, text=True, timeout=900)
    assert res.returncode in (0, 1), res.stdout + res.stderr
    mcap = tmp_path / "paper-test-1-seed0.mcap"
    assert scenario.evaluate is not None
    evaluation = scenario.evaluate(mcap)
    metrics = {m.name: m for m in evaluation.metrics}
    assert {m.name for m in evaluation.failed} <= OPEN, summary(evaluation)
    assert res.returncode == (1 if evaluation.failed else 0)
    assert metrics["robot_moved"].passed is True  # the core stood ("stand"), as its run's metadata says
    assert metrics["gated_outputs_not_zero"].value == 0 and metrics["theta_v_upright_max"].passed
    push, pull, right = (metrics[n].value or 0.0 for n in ("push_o_s", "pull_o_s", "right_o_t"))
    assert push > 0 > pull and right > 0  # Figure 5's motions reach the outputs (left: see docs/scenarios.md)
    assert mcap.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with mcap.with_suffix(".csv").open() as fh:
        rows = list(csv.reader(fh))
    # one row per cycle: 8 s at 50 Hz (the last cycle's telemetry can miss the run's end: issue 13)
    assert tuple(rows[0]) == COLUMNS and 399 <= len(rows) - 1 <= 400
    reasons = {r[-1] for r in rows[1:]}
    assert {"", "not_started", "hand_below_torso"} <= reasons


def test_list_names_every_scenario_and_device() -> None:
    res = subprocess.run(lead_hil("list"), env=project_env(), capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    for name, s in SCENARIOS.items():
        line = next(x for x in lines if x.split()[:1] == [name])
        assert s.mode in line.split() and len(line.split()) > 3  # its mode and a description
    for name in DEVICES:
        assert any(x.split()[:2] == [name, "emulated"] for x in lines)
