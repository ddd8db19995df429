"""Recordings that cannot be read back get a one-line error saying what they are and what to do (before:
the MCAP reader's InvalidMagic or RecordLengthLimitExceeded tracebacks), and `lead-hil recover` saves
what a killed run's recording holds. Real files: a CSV, a recording whose writer was SIGKILLed, and a
run on a mixed rig (the MTi real)."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import can
import pytest

from conftest import lead_hil, project_env
from hil import rigfile
from hil.recording import reader
from hil.run import exit_codes

KILLED = """
import os, signal, sys
from hil.recording.writer import Recorder
rec = Recorder(sys.argv[1], chunk_size=4096)
rec.metadata("run", {"scenario": "walk", "emulated": "encoders"})
for i in range(5000):
    rec.serial(i * 0.001, "encoders", "device_to_host", bytes(range(40)))
    rec.json("/core/cycle", i * 0.001, {"t": i * 0.001, "k": i})
os.kill(os.getpid(), signal.SIGKILL)
"""


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(lead_hil(*args), capture_output=True, text=True, timeout=120, env=project_env())


def _one_line(done: subprocess.CompletedProcess[str]) -> str:
    lines = [ln for ln in done.stderr.splitlines() if not ln.startswith("pybullet build time")]
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    return lines[0]


@pytest.fixture(scope="module")
def killed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("killed") / "walk-seed0.mcap"
    proc = subprocess.run([sys.executable, "-c", KILLED, str(path)], env=project_env(), timeout=60)
    assert proc.returncode == -signal.SIGKILL
    return path


def test_a_csv_is_not_a_recording(tmp_path: Path) -> None:
    csv = tmp_path / "paper_test1.csv"
    csv.write_text("t,o_s,o_t\n0.0,0.1,0.2\n")
    with pytest.raises(reader.RecordingError, match="not an MCAP recording"):
        reader.read(csv)
    for command in ("replay", "recover"):
        done = _cli(command, str(csv))
        assert done.returncode == exit_codes.USAGE
        assert _one_line(done) == (f"lead-hil {command}: {csv}: not an MCAP recording (it does not begin "
                                   "with MCAP's magic bytes)")


def test_a_killed_recording_points_to_recover_which_saves_it(killed: Path) -> None:
    with pytest.raises(reader.CutShort, match=f"lead-hil recover {killed}"):
        reader.read(killed)
    done = _cli("replay", str(killed))
    assert done.returncode == exit_codes.USAGE and "cut short" in _one_line(done)
    done = _cli("recover", str(killed))
    fixed = killed.with_name("walk-seed0-recovered.mcap")
    assert done.returncode == 0 and f"into {fixed}" in done.stdout, done.stderr
    saved = int(done.stdout.split()[1])
    rec = reader.read(fixed)  # finished: the seeking reader opens it
    assert saved >= 9800 and len(rec.serial["encoders"]) + len(rec.cycles) == saved
    assert rec.emulated() == {"encoders"}
    again = _cli("recover", str(killed))
    assert again.returncode == exit_codes.USAGE and "exists: give --force" in _one_line(again)
    assert _cli("recover", str(killed), "--force").returncode == 0


def test_python_can_s_reader_says_the_same(killed: Path) -> None:
    with pytest.raises(reader.CutShort, match="lead-hil recover"):
        can.LogReader(killed)


def test_a_truncated_file_is_cut_short(tmp_path: Path, killed: Path) -> None:
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(killed.read_bytes()[:50_000])
    with pytest.raises(reader.CutShort):
        reader.read(cut)


@pytest.mark.slow
def test_a_mixed_rig_recording_names_what_a_replay_would_miss(tmp_path: Path) -> None:
    # before: KeyError: 'mti' from the replay rig's core configuration
    env = tmp_path / "mixed.toml"
    emulated = '[devices.mti]\nmode = "emulated"\nmodel = "mti-1g"'
    env.write_text(rigfile.DEFAULT_PATH.read_text().replace(emulated, '[devices.mti]\nmode = "real"\n'
                                                                      'port = "/dev/null"'))
    run = _cli("run", "walk", "--no-core", "--env", str(env), "--duration", "0.2", "--out", str(tmp_path))
    assert run.returncode == 0, run.stderr
    done = _cli("replay", str(tmp_path / "walk-seed0.mcap"))
    assert done.returncode == exit_codes.USAGE
    assert _one_line(done).startswith(f"lead-hil replay: {tmp_path / 'walk-seed0.mcap'}: mti real in the "
                                      "recorded rig")
