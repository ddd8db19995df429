"""The fault campaign (issue 15): every fault kind has a defined safe reaction, the matrix covers every
kind, and CI's slice runs on the rig with the core and is safe: under pytest-xdist's workers and on a
local Dask cluster of two workers on loopback."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil.campaign import matrix, safety
from hil.campaign.table import table
from hil.campaign.task import run
from hil.fault_kinds import KINDS
from hil.faults.fault import parse

ROOT = Path(__file__).resolve().parent.parent


def test_every_fault_kind_on_every_target_has_a_safe_reaction_written_down() -> None:
    doc = (ROOT / "docs" / "safety.md").read_text()
    for name, kind in KINDS.items():
        for target in kind.targets:
            safety.safe(name, target)  # raises for one without
        assert f"`{name}`" in doc, name


def test_the_matrix_has_every_kind_and_its_cells_parse() -> None:
    cells = matrix.full()
    assert {parse(c.fault, KINDS).kind for c in cells} == set(KINDS)
    assert len({c.name for c in cells}) == len(cells)  # each its own folder
    assert {c.fault for c in matrix.ci_slice()} <= {c.fault for c in cells}


@pytest.mark.slow
@pytest.mark.parametrize("cell", matrix.ci_slice(), ids=lambda c: c.name)
def test_ci_s_slice_of_the_campaign_is_safe(cell: matrix.Cell, tmp_path: Path) -> None:
    row = run(cell, tmp_path)
    print(table([row]))
    assert row.passed, f"{row.why} (its recording: {row.recording})"


@pytest.mark.slow
def test_the_campaign_runs_on_a_local_dask_cluster_of_two_workers(tmp_path: Path) -> None:
    from hil.campaign.cluster import run_on_cluster
    cells = [matrix.Cell("walk", 0, "drive.emcy@3:target=right,code=following_error"),
             matrix.Cell("walk", 1, "kinect.unplug@3+1:target=kinect")]
    rows = run_on_cluster(cells, tmp_path, workers=2)
    assert [r.cell for r in rows] == cells  # gathered in the cells' order, each from its own run
    assert all(r.passed for r in rows), table(rows)
    assert len({r.recording for r in rows}) == 2 and all(Path(r.recording).exists() for r in rows)
