"""`lead-hil paper-test1` end to end in a subprocess: the CSV's columns and the bent-waist gate."""

from __future__ import annotations

import csv
import math
import subprocess
from pathlib import Path

import pytest

from conftest import lead_hil, project_env
from hil.scenarios.paper_test1 import BEND, START_TICK, TICKS

# the issue's list, verbatim: t, then each point's x, y, z, then eq. 13-21's values and the reason
POINTS = ("hand", "shoulder_l", "shoulder_r", "torso")
COLUMNS = ["t", *(f"{p}_{c}" for p in POINTS for c in "xyz"), "D_SH", "theta_E", "theta_H", "theta_V"]
COLUMNS += ["O_S", "O_T", "O_D", "reason"]


@pytest.mark.slow
def test_paper_test1_writes_csv_and_png_and_gates_the_bent_waist(tmp_path: Path) -> None:
    res = subprocess.run(
        lead_hil("paper-test1", "--out", str(tmp_path)),
        env=project_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    assert str(tmp_path / "paper_test1.csv") in res.stdout and str(tmp_path / "paper_test1.png") in res.stdout
    assert (tmp_path / "paper_test1.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with (tmp_path / "paper_test1.csv").open() as fh:
        reader = csv.reader(fh)
        assert next(reader) == COLUMNS
        rows = [dict(zip(COLUMNS, r, strict=True)) for r in reader]
    assert len(rows) == TICKS
    assert all(r["reason"] == "not_started" for r in rows[:START_TICK])
    inner = rows[BEND[0] + 8 : BEND[1] - 8]
    for r in inner:  # bent at the waist, hand above the torso: theta_V over 45 deg gates the outputs
        assert r["reason"] == "bent_waist"
        assert float(r["theta_V"]) >= math.pi / 4 and float(r["hand_z"]) > float(r["torso_z"])
        assert float(r["O_S"]) == 0.0 and float(r["O_T"]) == 0.0 and float(r["O_D"]) > 0.3
    upright = rows[BEND[0] - 30 : BEND[0] - 5] + rows[BEND[1] + 10 : BEND[1] + 30]
    assert all(r["reason"] == "" and float(r["theta_V"]) < math.pi / 4 for r in upright)
    assert any(abs(float(r["O_T"])) > 0.2 for r in upright)  # the turns are live
