"""One cell of the campaign: the scenario with its fault on a rig of its own (`lead-hil run --fault` as
its own process: its own ports, hub, sockets and recording), then the fault's reaction judged."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from hil.campaign.matrix import DURATION, Cell
from hil.campaign.safety import judge
from hil.fault_kinds import KINDS
from hil.faults.fault import parse
from hil.scenarios import metrics, series
from hil.scenarios.reactions import reactions


@dataclass(frozen=True)
class Row:
    cell: Cell
    exit_status: int
    reaction: str
    react_s: float | None
    stop_distance: float | None
    speed: float | None
    passed: bool
    why: str
    recording: str


def _failed(cell: Cell, status: int, why: str, recording: str) -> Row:
    return Row(cell, status, "", None, None, None, False, why, recording)


def run(cell: Cell, folder: Path, duration: float = DURATION) -> Row:
    folder.mkdir(parents=True, exist_ok=True)
    parse(cell.fault, KINDS)  # a bad cell fails here, before its run
    argv = [sys.executable, "-m", "hil.cli", "run", cell.scenario, "--seed", str(cell.seed), "--duration",
            f"{duration:g}", "--fault", cell.fault, "--out", str(folder), "--force"]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=1200)
    mcap = folder / f"{cell.scenario}-seed{cell.seed}.mcap"
    (folder / "run.log").write_text(done.stdout + done.stderr)
    if not mcap.exists():
        return _failed(cell, done.returncode, f"no recording: {done.stderr[-300:]}", "")
    s = series.read(mcap)
    found = reactions(s)
    if not found:
        return _failed(cell, done.returncode, "the fault never took effect", str(mcap))
    r = found[0]
    collided = any(m.name == "collision" and m.value for m in metrics.collision(s))
    v = judge(r, collided)
    passed = v.passed and done.returncode in (0, 1)  # 1: a scenario's verdict, not the rig, failed
    why = v.why if done.returncode in (0, 1) else f"the run ended with exit status {done.returncode}"
    return Row(cell, done.returncode, r.reaction, r.react_s, r.stop_distance, r.speed, passed, why, str(mcap))
