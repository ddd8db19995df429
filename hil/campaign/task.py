"""One cell of the campaign: the scenario with its fault on a rig of its own (`lead-hil run` as its own
process: its own ports, hub, sockets and recording), then each fault's reaction judged."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from hil import rigfile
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


def _rig_file(cell: Cell, folder: Path) -> Path:
    """The all-emulated rig file with the cell's fault as its [[faults]] table (what a user would write)."""
    f = parse(cell.fault, KINDS)  # checked here, so that a bad cell fails before its run
    values = {"kind": f.kind, "target": f.target, "start": f.start, "duration": f.duration,
              **{f"params.{k}": v for k, v in f.params.items()}}
    lines = [f"{k} = {json.dumps(v)}" for k, v in values.items()]  # JSON's strings and numbers are TOML's
    path = folder / "rig.toml"
    path.write_text(rigfile.DEFAULT_PATH.read_text() + "\n[[faults]]\n" + "\n".join(lines) + "\n")
    return path


def _failed(cell: Cell, status: int, why: str, recording: str) -> Row:
    return Row(cell, status, "", None, None, None, False, why, recording)


def run(cell: Cell, folder: Path, duration: float = DURATION) -> Row:
    folder.mkdir(parents=True, exist_ok=True)
    argv = [sys.executable, "-m", "hil.cli", "run", cell.scenario, "--seed", str(cell.seed), "--duration",
            f"{duration:g}", "--env", str(_rig_file(cell, folder)), "--out", str(folder), "--force"]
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
