"""bench/bench_lead.py runs end to end (the rig, the core as its own process, a short walk) and prints a
real-time factor and each part's share of the wall time, which together make the whole."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from conftest import ROOT, project_env

SHARE = re.compile(r"^  (\S.*?)\s+(\d+\.\d) %\s+\d+\.\d( /\s+-?\d+\.\d)?$", re.M)  # share, wall / CPU


@pytest.mark.slow
def test_bench_lead_prints_the_real_time_factor_and_shares_that_make_the_whole() -> None:
    done = subprocess.run([sys.executable, "bench/bench_lead.py", "--duration", "0.5", "--depth", "320x240"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300, env=project_env())
    assert done.returncode == 0, done.stderr + done.stdout
    out = done.stdout
    rtf = re.search(r"depth 320x240, (\d+\.\d) s of world time with the core: .* real-time factor (\d+\.\d+)",
                    out)
    assert rtf is not None, out
    assert abs(float(rtf.group(1)) - 0.5) < 0.05 and float(rtf.group(2)) > 0, out
    shares = {name: float(v) for name, v, _ in SHARE.findall(out)}
    assert all(cpu for _, _, cpu in SHARE.findall(out)), out  # each part's CPU time beside its wall time
    assert {"physics", "depth", "laser", "hub", "core wait", "recorder", "emulator mti"} <= set(shares), out
    # "rest of the loop" fills the wall time up; the parts (exclusive, the rig's thread only) must not
    # exceed it: printed to 0.1 %, the rounding stays well below 1 %
    assert abs(sum(shares.values()) - 100.0) < 1.0, out
    assert re.search(r"recorder overhead \d+\.\d %", out) and "core exit status" in out, out
