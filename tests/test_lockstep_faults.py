"""A device falls silent in a lockstep run with the core (issue 15): the rig runs time on while the core
waits for the silent stream, the core goes on without it after timing.stream_wait and declares it lost
after timing.stream_timeout of its master's time (the IMU: the hand from the linkage alone), and the
run replays without a divergence."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from conftest import lead_hil, project_env
from hil import rigfile
from hil.recording import reader


@pytest.mark.slow
def test_a_pulled_imu_cable_is_a_lost_stream_the_lead_goes_on_without(tmp_path: Path) -> None:
    env = tmp_path / "rig.toml"
    env.write_text(rigfile.DEFAULT_PATH.read_text()
                   + '[[faults]]\nkind = "serial.unplug"\ntarget = "mti"\nstart = 1.0\nduration = 0.8\n')
    argv = lead_hil("run", "walk", "--duration", "3", "--env", str(env), "--out", str(tmp_path))
    done = subprocess.run(argv, capture_output=True, text=True, timeout=600, env=project_env())
    assert done.returncode == 0, done.stdout + done.stderr
    rec = reader.read(tmp_path / "walk-seed0.mcap")
    assert rec.core_wait is not None and rec.core_wait["timeouts"] == []
    assert rec.core_wait["waited_events"] > 0 and rec.core_wait["skipped_cycles"] > 0
    first = rec.cycling
    assert first is not None
    lost = [e for e in rec.events if e["event"] == "stream_lost"]
    back = [e for e in rec.events if e["event"] == "stream_back"]
    assert [e["stream"] for e in lost] == ["imu"] and [e["stream"] for e in back] == ["imu"]
    # from 1.0 s + the 0.5 s stream timeout to about when the MTi's samples are back (1.8 s): the hand from
    # the linkage alone, flagged, and the robot goes on leading (the IMU holds nothing)
    alone = [c for c in rec.cycles if c["ekf"]["health"]["mode"] == "update_only"]
    t = [c["t"] - first["first"] for c in alone]
    assert t and 1.0 < t[0] < 1.1 and 1.75 < t[-1] < 1.9
    assert not any(c["controller"]["hold"] for c in alone) and max(c["command"]["v"] for c in alone) > 0.02
    argv = lead_hil("replay", str(tmp_path / "walk-seed0.mcap"))
    done = subprocess.run(argv, capture_output=True, text=True, timeout=600, env=project_env())
    assert done.returncode == 0 and "no divergence" in done.stdout, done.stdout + done.stderr
