"""Bad command-line input to the real `lead-hil` is one line on stderr and a non-zero exit: never a
traceback, a hang, a run that never ends or does nothing, or a file deleted."""

from __future__ import annotations

import socket
import subprocess
from pathlib import Path

import pytest

from conftest import ROOT, lead_hil, project_env

BANNER = "pybullet build time:"  # pybullet's own line on stderr whenever it is imported


def fails(*args: str, timeout: float = 120) -> tuple[int, str]:
    """Run `lead-hil ARGS`; the exit status and its one line of error (asserted to be one line)."""
    done = subprocess.run(lead_hil(*args), cwd=ROOT, env=project_env(), capture_output=True, text=True,
                          timeout=timeout)
    lines = [ln for ln in done.stderr.splitlines() if not ln.startswith(BANNER)]
    assert done.returncode != 0, done.stdout
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    return done.returncode, lines[0]


@pytest.mark.parametrize("args,message", [
    (("--seed", "-1"), "argument --seed: -1 is outside 0..4294967295"),
    (("--seed", "99999999999999999999"), "argument --seed: 99999999999999999999 is outside 0..4294967295"),
    (("--duration", "nan"), "argument --duration: nan is outside 0.001..86400"),
    (("--duration", "inf"), "argument --duration: inf is outside 0.001..86400"),
    (("--duration", "-5"), "argument --duration: -5 is outside 0.001..86400"),
    (("--out", "/proc/lead-hil-out"), "argument --out: cannot write in /proc: No such file or directory"),
    (("--out", str(ROOT / "README.md")), f"argument --out: {ROOT / 'README.md'} is not a directory"),
    (("--out", str(ROOT / "README.md" / "x")), f"argument --out: {ROOT / 'README.md'} is not a directory"),
    (("--env", str(ROOT / "hil")), f"argument --env: {ROOT / 'hil'}: a directory, not a file"),
])
def test_run_refuses_bad_arguments(args: tuple[str, ...], message: str) -> None:
    assert fails("run", "walk", *args) == (2, f"lead-hil run: error: {message}")


def test_run_refuses_a_rig_file_that_is_not_utf8(tmp_path: Path) -> None:
    env = tmp_path / "rig.toml"
    env.write_bytes(b"# rig \xff\n")
    assert fails("run", "walk", "--env", str(env)) == (
        2, f"lead-hil run: error: argument --env: {env}: not UTF-8 text (byte 0xFF on line 1)")


@pytest.mark.parametrize("edit,key,problem", [
    (("start_at = 1.0", "start_at = 1e300"), "core.start_at", "1e+300 is outside 0..60"),
    (("duration = 10.0", "duration = -5.0"), "world.duration", "-5.0 is outside 0.001..86400"),
    (("duration = 10.0", "duration = inf"), "world.duration", "inf is not a finite number"),
    (('out = "runs"', 'out = "/proc/runs"'), "recorder.out",
     "cannot write in /proc: No such file or directory"),
])
def test_run_refuses_a_rig_file_that_would_never_end_or_do_nothing(tmp_path: Path, edit: tuple[str, str],
                                                                     key: str, problem: str) -> None:
    text = (ROOT / "hil" / "data" / "rig.toml").read_text()
    assert edit[0] in text
    env = tmp_path / "rig.toml"
    env.write_text(text.replace(*edit, 1))
    assert fails("run", "walk", "--env", str(env)) == (2, f"lead-hil run: {env}: {key}: {problem}")


def test_the_laser_port_of_a_rig_in_use_is_one_line(tmp_path: Path) -> None:
    text = (ROOT / "hil" / "data" / "rig.toml").read_text()
    usb = 'transport = "usb"'
    assert usb in text
    with socket.create_server(("127.0.0.1", 0)) as busy:
        port = busy.getsockname()[1]
        env = tmp_path / "rig.toml"
        env.write_text(text.replace(usb, f'transport = "ethernet"\ntcp_port = {port}', 1))
        code, line = fails("run", "walk", "--env", str(env), "--no-core", "--duration", "0.1",
                           "--out", str(tmp_path))
    # a set-up error (hil/exit_codes.py), one line
    assert (code, line) == (2, f"lead-hil run: cannot listen on TCP 127.0.0.1:{port}: Address already in use")


def test_a_second_laser_on_the_same_port_is_one_line() -> None:
    with socket.create_server(("127.0.0.1", 0)) as first:
        port = first.getsockname()[1]
        assert fails("emulate", "laser", "--tcp", f"127.0.0.1:{port}") == (
            1, f"lead-hil emulate: cannot listen on TCP 127.0.0.1:{port}: Address already in use")


@pytest.mark.parametrize("device", ["mti", "laser", "encoders", "stargazer"])
def test_link_in_a_missing_directory_is_one_line(device: str) -> None:
    assert fails("emulate", device, "--link", "/nonexistent/dir/tty") == (
        2, f"lead-hil emulate {device}: error: argument --link: /nonexistent/dir is not a directory")


@pytest.mark.parametrize("args,kind", [(("emulate", "mti", "--link"), "symlink"),
                                       (("emulate", "kinect", "--socket"), "socket")])
def test_a_path_to_make_never_deletes_a_file(tmp_path: Path, args: tuple[str, ...], kind: str) -> None:
    victim = tmp_path / "notes.txt"
    victim.write_text("keep me\n")
    assert fails(*args, str(victim)) == (
        2, f"lead-hil {args[0]} {args[1]}: error: argument {args[2]}: {victim} exists and is not a {kind}: "
           "it is left alone")
    assert victim.read_text() == "keep me\n"


@pytest.mark.parametrize("args,message", [
    (("emulate", "mti", "--seed", "-1"), "argument --seed: -1 is outside 0..4294967295"),
    (("emulate", "mti", "--clock-ppm", "nan"), "argument --clock-ppm: nan is outside -1000..1000"),
    (("emulate", "laser", "--tcp", "127.0.0.1:70000"), "argument --tcp: 70000 is outside 0..65535"),
    (("emulate", "laser", "--pose", "0", "inf", "0"), "argument --pose: inf is outside -1000..1000"),
    (("emulate", "stargazer", "--map", "/nonexistent.toml"),
     "argument --map: /nonexistent.toml: no such file"),
    (("emulate", "stargazer", "--map", "/proc"), "argument --map: /proc: a directory, not a file"),
    (("emulate", "stargazer", "--circle", "-1"), "argument --circle: -1 is outside 0..100"),
    (("emulate", "drives", "--can", "[1]"), "argument --can: expected a JSON object"),
    (("emulate", "drives", "--can", "{}", "--nodes", "1,200"), "argument --nodes: 200 is outside 1..127"),
    (("emulate", "drives", "--can", "{}", "--nodes", "1,1"),
     "argument --nodes: 1,1: a node ID is listed twice"),
    (("emulate", "kinect", "--frames", "0"), "argument --frames: 0 is outside 1..100000"),
    (("can-hub", "--port", "-1"), "argument --port: -1 is outside 0..65535"),
    (("can-hub", "--bitrate", "0"), "argument --bitrate: 0 is outside 10000..1000000"),
    (("paper-test1", "--out", "/proc/x", "--seed", "1"), "argument --out: cannot write in /proc: "
                                                         "No such file or directory"),
    (("ekf-loop", "--out", "/tmp", "--description", "/proc"), "argument --description: /proc: a directory, "
                                                              "not a file"),
])
def test_every_command_checks_its_arguments(args: tuple[str, ...], message: str) -> None:
    prog = " ".join(a for a in args[:2] if not a.startswith("-")) if args[0] == "emulate" else args[0]
    assert fails(*args) == (2, f"lead-hil {prog}: error: {message}")
