"""What a run tells its user (docs/rig.md, "Exit status"): a dead core ends the run at once with its own
exit status, a signal ends it with 128 + its number, the run's folder goes on every way out (and a
killed run's at the next start), the recording is never silently renamed or overwritten and is not
left empty, and unusable recordings get a one-line error. Real processes throughout."""

from __future__ import annotations

import os
import re
import select
import signal
import subprocess
import time
from pathlib import Path

import pytest

from conftest import laser_port_taken, lead_hil, project_env
from hil import rigfile
from hil.run import exit_codes
from hil.run.folder import clean_stale
from hil.run_watch import SILENT_CYCLES


def _start(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(lead_hil("run", "walk", *args), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=project_env())


def _until(proc: subprocess.Popen[str], pattern: str, timeout: float) -> list[str]:
    """The run's stdout lines up to the first that matches `pattern`."""
    assert proc.stdout is not None
    lines: list[str] = []
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if not select.select([proc.stdout], [], [], 0.5)[0]:
            continue
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if re.search(pattern, line):
            return lines
    proc.kill()
    raise AssertionError(f"no {pattern!r} in {timeout} s: {lines} {proc.communicate()[1][-2000:]}")


def _wait(proc: subprocess.Popen[str], timeout: float) -> tuple[str, str]:
    """Its output once it has ended; killed (and the test failed) if it has not within `timeout` s."""
    try:
        return proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise


def _children(pid: int) -> list[int]:
    return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]


def _cmdline(pid: int) -> str:
    return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()


def _running(pid: int) -> bool:
    """Not ended (a zombie that its new parent has not reaped yet has ended)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _core(rig: int, timeout: float) -> int:
    """The pid of the rig's core process, once it has started."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if found := [p for p in _children(rig) if " core --config " in _cmdline(p)]:
            return found[0]
        time.sleep(0.1)
    raise AssertionError("the rig started no core")


def _folder(lines: list[str]) -> Path:
    """The run's temporary folder, from the ports it printed."""
    m = next(re.search(r"(/\S*lead-hil-rig-[^/]+)/", line) for line in lines if "tty-" in line)
    assert m is not None
    return Path(m.group(1))


@pytest.mark.slow
def test_a_core_killed_mid_run_ends_the_run_within_a_cycle_timeout(tmp_path: Path) -> None:
    # before: the lockstep rig waited out core_timeout (2 s) at every cycle and said nothing
    proc = _start("--duration", "120", "--out", str(tmp_path))
    lines = _until(proc, r"core: cycling", timeout=240)
    core = _core(proc.pid, timeout=10)
    time.sleep(0.5)
    os.kill(core, signal.SIGKILL)
    killed = time.monotonic()
    _, err = _wait(proc, 60)
    ended = time.monotonic() - killed
    print(f"the rig ended {ended:.2f} s after the core was killed")
    assert proc.returncode == exit_codes.PEER_DIED, err
    assert "the core's process ended mid-run (killed by SIGKILL)" in err and "Traceback" not in err, err
    # the cycle timeout (2 s, hil/data/rig.toml), then the rig's own close (hub, recorder, world)
    assert ended < rigfile.load().core_timeout + 8.0
    assert not _folder(lines).exists()
    assert (tmp_path / "walk-seed0.mcap").stat().st_size > 100_000  # kept: it has the run up to the death


@pytest.mark.slow
@pytest.mark.parametrize(("child", "extra", "said"), [
    ("hil.recording.process", (), "the recorder's process ended mid-run (killed by SIGKILL)"),
    ("hil.delivery.worker", ("--realtime",), "the serial lines ended mid-run (killed by SIGKILL)"),
])
def test_a_dead_recorder_or_delivery_worker_ends_the_run_with_one_line(tmp_path: Path, child: str,
                                                                         extra: tuple[str, ...],
                                                                         said: str) -> None:
    # before: a RecorderError / RuntimeError traceback, exit status 1
    proc = _start("--no-core", *extra, "--duration", "120", "--out", str(tmp_path))
    _until(proc, r"^kinect:", timeout=120)
    time.sleep(2.0)
    os.kill(next(p for p in _children(proc.pid) if child in _cmdline(p)), signal.SIGKILL)
    _, err = _wait(proc, 60)
    assert proc.returncode == exit_codes.PEER_DIED, err
    assert said in err and "Traceback" not in err, err


@pytest.mark.slow
def test_a_core_that_lives_but_answers_nothing_ends_the_run(tmp_path: Path) -> None:
    # a hung core (here: stopped) made the rig wait out 2 s at every cycle, for ever
    proc = _start("--duration", "120", "--out", str(tmp_path))
    _until(proc, r"core: cycling", timeout=240)
    core = _core(proc.pid, timeout=10)
    time.sleep(0.5)
    os.kill(core, signal.SIGSTOP)
    _, err = _wait(proc, 90)
    assert proc.returncode == exit_codes.PEER_DIED, err
    assert f"the core (pid {core}, alive) has answered none of the last {SILENT_CYCLES} cycles" in err, err
    assert not _running(core)  # continued and stopped by the rig's close


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_the_run_with_its_status_and_removes_its_folder(tmp_path: Path, sig: int) -> None:
    proc = _start("--no-core", "--duration", "120", "--realtime", "--out", str(tmp_path))
    lines = _until(proc, r"^kinect:", timeout=120)
    time.sleep(1.0)
    proc.send_signal(sig)
    out, err = _wait(proc, 60)
    assert proc.returncode == 128 + sig, err
    assert "interrupted" in err and "Traceback" not in err, err
    assert f"wrote {tmp_path / 'walk-seed0.mcap'}" in out
    assert not _folder(lines).exists()


@pytest.mark.slow
def test_a_signal_before_the_loop_begins_still_cleans_up(tmp_path: Path) -> None:
    # SIGTERM's default action ended the rig at once: the folder (sockets, links) stayed behind
    proc = _start("--duration", "120", "--out", str(tmp_path))
    lines = _until(proc, r"^core:", timeout=120)
    core = _core(proc.pid, timeout=120)  # its start-up (lockstep) is under way
    proc.send_signal(signal.SIGTERM)
    _, err = _wait(proc, 60)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "Traceback" not in err, err
    # Start-up does not look for the signal, so the rig is unwound; should the start-up have ended first
    # (a fast machine), the loop ends the run in order instead. Either way: one line, and nothing left.
    assert ("interrupted by SIGTERM before the run could end in order" in err
            or "lead-hil run: interrupted at " in err), err
    assert not _folder(lines).exists()
    assert not _running(core)  # stopped, not left running on its own


@pytest.mark.slow
def test_a_killed_run_s_folder_is_removed_at_the_next_start(tmp_path: Path) -> None:
    proc = _start("--no-core", "--duration", "120", "--out", str(tmp_path))
    folder = _folder(_until(proc, r"^kinect:", timeout=120))
    proc.kill()
    proc.communicate(timeout=30)
    assert folder.exists()  # SIGKILL: nothing of the rig ran
    mine = Path(f"/tmp/lead-hil-rig-{os.getpid()}-alive")
    mine.mkdir(exist_ok=True)
    try:
        removed = clean_stale()
        assert folder in removed and not folder.exists()
        assert mine.exists()  # its owner (this test) is alive
    finally:
        mine.rmdir()


@pytest.mark.slow
def test_a_rig_killed_outright_takes_its_core_with_it(tmp_path: Path) -> None:
    # before: the core ran on, orphaned, its ports gone quiet
    proc = _start("--duration", "120", "--out", str(tmp_path))
    _until(proc, r"core: cycling", timeout=240)
    core = _core(proc.pid, timeout=10)
    proc.kill()
    _wait(proc, 30)
    end = time.monotonic() + 15
    while _running(core) and time.monotonic() < end:
        time.sleep(0.1)
    assert not _running(core), "the core outlived its rig"


@pytest.mark.slow
def test_the_recording_is_never_silently_renamed_or_overwritten(tmp_path: Path) -> None:
    argv = lead_hil("run", "walk", "--no-core", "--duration", "0.2", "--out", str(tmp_path))
    first = subprocess.run(argv, capture_output=True, text=True, timeout=120, env=project_env())
    assert first.returncode == 0, first.stderr
    mcap = tmp_path / "walk-seed0.mcap"
    before = mcap.read_bytes()
    again = subprocess.run(argv, capture_output=True, text=True, timeout=120, env=project_env())
    assert again.returncode == exit_codes.USAGE
    assert again.stderr.strip().splitlines()[-1] == (
        f"lead-hil run: {mcap} exists: give --force to overwrite it, or another --out")
    assert mcap.read_bytes() == before and sorted(p.name for p in tmp_path.glob("*.mcap")) == [mcap.name]
    forced = subprocess.run([*argv, "--force"], capture_output=True, text=True, timeout=120,
                            env=project_env())
    assert forced.returncode == 0 and f"wrote {mcap}" in forced.stdout, forced.stderr


def test_a_run_that_fails_before_recording_leaves_no_empty_file(tmp_path: Path) -> None:
    # the laser's TCP port is taken: the rig cannot be built (before: a traceback and a 302-byte file)
    with laser_port_taken(tmp_path) as (env, _):
        done = subprocess.run(lead_hil("run", "walk", "--env", str(env), "--out", str(tmp_path)),
                              capture_output=True, text=True, timeout=120, env=project_env())
    assert done.returncode == exit_codes.USAGE, done.stderr
    assert "Traceback" not in done.stderr and "Address already in use" in done.stderr, done.stderr
    assert not (tmp_path / "walk-seed0.mcap").exists()
