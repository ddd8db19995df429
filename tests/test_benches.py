"""Every benchmark says what it measures on --help and refuses options it does not take."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, project_env

BENCHES = sorted(p for p in (ROOT / "bench").glob("bench_*.py"))


@pytest.mark.parametrize("bench", BENCHES, ids=lambda p: p.stem)
def test_help_describes_the_bench_and_runs_nothing(bench: Path) -> None:
    out = subprocess.run([sys.executable, str(bench), "--help"], capture_output=True, text=True,
                         env=project_env(), timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("usage:")
    first_doc_line = (bench.read_text().split('"""')[1].split("\n")[0]).strip()
    assert first_doc_line[:40] in " ".join(out.stdout.split())


@pytest.mark.parametrize("bench", BENCHES, ids=lambda p: p.stem)
def test_an_unknown_option_is_refused(bench: Path) -> None:
    out = subprocess.run([sys.executable, str(bench), "--no-such-option"], capture_output=True, text=True,
                         env=project_env(), timeout=120)
    assert out.returncode == 2
    assert "unrecognized arguments: --no-such-option" in out.stderr
