"""Replay (hil.replay, `lead-hil replay`): a lockstep run's device side played back to a fresh core
process gives the same frames on the bus and the same cycles; a changed output is found where it is."""

from __future__ import annotations

import dataclasses
import subprocess
from pathlib import Path

from conftest import lead_hil, project_env
from hil.recording import reader
from hil.recording.reader import Chunk
from hil.recording.replay_device import ReplayDevice
from hil.replay import compare


def test_a_reply_waits_for_the_host_bytes_that_came_before_it() -> None:
    dev = ReplayDevice([Chunk(0.0, True, b"hello"), Chunk(1.0, False, b"QT\n"),
                        Chunk(1.0, True, b"QT\n00P\n\n"), Chunk(1.5, True, b"late", written=1.2)])
    assert [e.data for e in dev.step(0.5, b"")] == [b"hello"]
    assert dev.next_event() is None and dev.step(5.0, b"QT") == []  # not all of the command yet
    assert dev.next_event() is None
    out = dev.step(5.0, b"\n")
    assert [(e.t, e.data) for e in out] == [(1.0, b"QT\n00P\n\n"), (1.5, b"late")] and dev.remaining == 0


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
    assert len(rep.cycles) == len(rec.cycles) >= 50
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
