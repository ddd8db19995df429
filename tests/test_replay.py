"""Replay (hil.replay, `lead-hil replay`): a lockstep run's device side played back to a fresh core
process gives the same frames on the bus and the same cycles; a changed output is found where it is."""

from __future__ import annotations

import dataclasses
import subprocess
from pathlib import Path
from typing import Any

import pytest

from conftest import lead_hil, project_env
from hil.recording import reader
from hil.recording.reader import Chunk, Frame, Recording
from hil.recording.replay_device import ReplayDevice
from hil.replay import compare

T0, PERIOD = 3.64, 0.02


def test_a_reply_waits_for_the_host_bytes_that_came_before_it() -> None:
    dev = ReplayDevice([Chunk(0.0, True, b"hello"), Chunk(1.0, False, b"QT\n"),
                        Chunk(1.0, True, b"QT\n00P\n\n"), Chunk(1.5, True, b"late", written=1.2)])
    assert [e.data for e in dev.step(0.5, b"")] == [b"hello"]
    assert dev.next_event() is None and dev.step(5.0, b"QT") == []  # not all of the command yet
    assert dev.next_event() is None
    out = dev.step(5.0, b"\n")
    assert [(e.t, e.data) for e in out] == [(1.0, b"QT\n00P\n\n"), (1.5, b"late")] and dev.remaining == 0


def lockstep(waited: int, ahead: int, timeouts: tuple[int, ...] = (), sent: int = 0) -> Recording:
    """A lockstep run's record of its cycles: the `waited` cycles its rig waited for (timed out on the
    1-based `timeouts`), the core's telemetry of those and of `ahead` more it ran before it stopped, and
    its SYNC for each, released at the cycle's boundary (`sent` more as it stopped, at the last one)."""
    cycles: list[dict[str, Any]] = [
        {"t": T0 + k * PERIOD, "k": k, "outputs": {"speed": 0.1 * k}, "command": {"v": 0.01 * k, "omega": 0}}
        for k in range(waited + ahead)]
    boundary = [T0 + k * PERIOD + 0.04 for k in range(waited)]
    sync = [Frame(t + 47e-6, 47e-6, 0x080, b"") for t in [*boundary, *[boundary[-1]] * sent]]
    return Recording(Path(f"waited-{waited}.mcap"), cycles=cycles, can=sync,
                     events=[{"event": "cycling", "first": T0, "period": PERIOD}],
                     core_wait={"cycles": waited, "timeouts": list(timeouts), "frame_gate_timeouts": 0,
                                "frames": waited})


def test_the_cycles_waited_for_are_compared_not_the_tail_the_run_cut_short() -> None:
    assert compare(lockstep(49, 1, sent=2), lockstep(49, 0)) is None  # the core ran ahead in one run only
    d = compare(lockstep(49, 1), lockstep(50, 1))  # the replay waited for one cycle more
    assert d is not None and d.what == "answered" and d.index == 49
    assert abs(d.t - (T0 + 49 * PERIOD)) < 1e-9 and d.recorded.startswith("49 cycles") and "50" in d.replayed
    d = compare(lockstep(49, 1), lockstep(49, 1, timeouts=(30,)))  # as many, one not answered in time
    assert d is not None and d.what == "answered" and d.index == 29
    gap = lockstep(49, 1)
    gap.cycles.pop(10)  # a cycle waited for whose telemetry is missing
    d = compare(lockstep(49, 1), gap)
    assert d is not None and d.what == "cycle" and d.index == 10
    extra = lockstep(49, 1, sent=1)
    assert extra.core_wait is not None
    extra.core_wait["frames"] += 1  # a frame more within the cycles waited for
    d = compare(lockstep(49, 1), extra)
    assert d is not None and d.what == "bus" and d.index == 49 and d.recorded == "none"


@pytest.mark.slow
def test_a_replayed_run_agrees_with_its_recording_and_a_change_is_found(tmp_path: Path) -> None:
    argv = lead_hil("run", "walk", "--duration", "1.0", "--out", str(tmp_path))
    done = subprocess.run(argv, capture_output=True, text=True, timeout=300, env=project_env())
    assert done.returncode == 0, done.stderr
    original = tmp_path / "walk-seed0.mcap"
    done = subprocess.run(lead_hil("replay", str(original)), capture_output=True, text=True, timeout=300,
                          env=project_env())
    assert done.returncode == 0, done.stdout + done.stderr
    assert "no divergence" in done.stdout
    rec, rep = reader.read(original), reader.read(tmp_path / "walk-seed0-replay.mcap")
    assert rec.core_wait is not None and rec.core_wait["cycles"] == 49  # T_0 + 0.96 s + cycle_lag: the end
    assert rep.core_wait == rec.core_wait  # as many cycles waited for, none timed out
    assert len(rep.cycles) >= 49 and len(rec.cycles) >= 49  # and maybe those the core ran ahead
    assert max(c["command"]["v"] for c in rep.cycles) > 0.02  # it led, as in the run
    # the comparison sees one changed frame of the core's, at its place
    frames = rec.master_frames()
    i = len(frames) // 2
    changed = dataclasses.replace(frames[i], data=bytes(b ^ 0xFF for b in frames[i].data) or b"\x00")
    tampered = dataclasses.replace(rec, can=[changed if f is frames[i] else f for f in rec.can])
    d = compare(rec, tampered)
    assert d is not None and d.what == "bus" and d.index == i and d.t == frames[i].end
    assert compare(rec, rep, until=rec.answered_until(0.04)) is None
    # its output is not overwritten silently (before: it was)
    again = subprocess.run(lead_hil("replay", str(original)), capture_output=True, text=True, timeout=300,
                           env=project_env())
    assert again.returncode == 2 and "walk-seed0-replay.mcap exists: give --force" in again.stderr
    assert reader.read(tmp_path / "walk-seed0-replay.mcap").cycles == rep.cycles
