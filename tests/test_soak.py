"""bench/bench_soak.py for 30 s (memory counted from 10 s on): a real-time walk with the core, whose
rig, core and recorder processes grow no more than the soak's bound scaled to the run's length (with
bench_soak's floor for a short run), and whose devices' timestamps keep their offset to the rig's
clock."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from conftest import ROOT, project_env


@pytest.mark.slow
def test_a_short_soak_stays_within_its_scaled_bounds() -> None:
    done = subprocess.run([sys.executable, "bench/bench_soak.py", "--minutes", "0.5", "--interval", "1"],
                          cwd=ROOT, capture_output=True, text=True, timeout=600, env=project_env())
    out = done.stdout
    assert "run: exit status 0" in out, out + done.stderr
    growth = dict(re.findall(r"^  (rig|core|recorder): .* growth ([-+]\d+\.\d)", out, re.M))
    assert set(growth) == {"rig", "core", "recorder"}, out
    spread = dict(re.findall(r"^  (encoders|laser): \d+ samples, .* spread (\d+\.\d+) ms", out, re.M))
    assert set(spread) == {"encoders", "laser"}, out
    assert done.returncode == 0 and out.rstrip().endswith("PASS"), out
