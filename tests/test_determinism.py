"""bench/bench_determinism.py, short: 3 consecutive seeded lockstep runs of walk with the core agree on
every recorded topic but the wall-clock measurements (the bench runs 20, with and without load)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from conftest import project_env

BENCH = Path(__file__).resolve().parents[1] / "bench" / "bench_determinism.py"


@pytest.mark.slow
def test_three_seeded_lockstep_runs_agree_on_every_topic() -> None:
    done = subprocess.run([sys.executable, str(BENCH), "--runs", "3"], capture_output=True, text=True,
                          timeout=900, env=project_env())
    assert done.returncode == 0, done.stdout + done.stderr
    assert "/can/can0" in done.stdout and "0 differ" in done.stdout, done.stdout
    for topic in ("/can/can0", "/core/cycle"):
        line = next(x for x in done.stdout.splitlines() if x.split()[:1] == [topic])
        assert "all 3 agree" in line, line
