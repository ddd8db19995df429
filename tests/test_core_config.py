"""The core's configuration: the example loads, every error names the file and the key, and the entry
point reports it in one line with a non-zero exit, no traceback."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from core_rig import toml

from conftest import ROOT, project_env
from core import app_config
from core.config import ConfigError
from core.drives import DifferentialDrives
from core.timebase import TimeBase
from firmware_emulators.cia402 import EDS_PATH

EXAMPLE = ROOT / "core" / "data" / "core.example.toml"


def example_text() -> str:
    """The example, with its drives' EDS (the vendor's file on a robot) pointing at the emulator's."""
    text = EXAMPLE.read_text()
    assert 'eds = "/opt/lead/lead_drive.eds"' in text
    return text.replace("/opt/lead/lead_drive.eds", str(EDS_PATH))


def test_the_example_loads(tmp_path: Path) -> None:
    (tmp_path / "core.toml").write_text(example_text())
    c = app_config.load(tmp_path / "core.toml")
    assert c.imu is not None and c.imu.model == "mti-1g" and c.imu.port == "/dev/ttyUSB0"
    assert (c.encoders.baudrate, c.encoders.model) == (460800, "mae2-board-v1")
    assert c.laser is not None and c.laser[1].fov == c.description.laser_fov
    assert c.stargazer is not None and len(c.stargazer[1].landmarks.landmarks) == 16
    assert c.kinect is not None and (c.kinect.source, c.kinect.width) == ("emu://kinect", 320)
    assert c.drives.path == "drives" and c.drives.table("can").raw("interface") == "socketcan"
    assert c.timing.stream_timeout == 0.5
    assert c.telemetry.socket == "/run/lead-core/telemetry.sock" and c.telemetry.mcap is None


def write(tmp_path: Path, edit: tuple[str, str]) -> Path:
    text = example_text()
    assert edit[0] in text
    p = tmp_path / "core.toml"
    p.write_text(text.replace(*edit, 1))
    return p


@pytest.mark.parametrize("edit,key", [
    (("[imu]\n", "[imu]\nbaud = 9600\n"), "imu.baud"),  # a typo is an unknown key
    (('model = "mti-1g"', 'model = "mti-2"'), "imu.model"),
    (("[encoders]\nmodel", "[encoder]\nmodel"), "encoders"),  # the time base is required
    (("stream_timeout = 0.5", "stream_timeout = -1"), "timing.stream_timeout"),
    (('description = "default"', 'description = "nowhere.toml"'), "<file>"),
    (("speed_gain = 1.0", "speed_gain = \"fast\""), "controller.speed_gain"),
    (('mode = "320x240"', 'mode = "1x1"'), "kinect.mode"),
    (("cluster = 1 ", "cluster = 0 "), "laser.cluster"),
    ((f'eds = "{EDS_PATH}"', 'eds = "/nonexistent.eds"'), "drives.eds"),
    (('mark_type = "HLD1L"', 'mark_type = "X"'), "stargazer.mark_type"),
])
def test_errors_name_the_file_and_the_key(tmp_path: Path, edit: tuple[str, str], key: str) -> None:
    with pytest.raises(ConfigError) as exc:
        app_config.load(write(tmp_path, edit))
    assert exc.value.key == key
    assert exc.value.file.endswith("core.toml" if key != "<file>" else "nowhere.toml")


def run_core(config: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "core", "--config", str(config)], cwd=ROOT,
                          env=project_env(), capture_output=True, text=True, timeout=60)


def test_the_entry_point_reports_a_config_error_without_a_traceback(tmp_path: Path) -> None:
    path = write(tmp_path, ("[timing]\n", "[timing]\nstream_timout = 1.0\n"))
    done = run_core(path)
    assert done.returncode == 2
    assert done.stderr.strip() == f"lead-core: configuration error: {path}: timing.stream_timout: unknown key"
    # [drives] is checked when the bus is opened, before any other device: still file and key
    path = write(tmp_path, ("feedback_cycles = 5", "feedback_cycles = 5\nnode = 3"))
    done = run_core(path)
    assert (done.returncode, done.stderr.strip()) == (
        2, f"lead-core: configuration error: {path}: drives.node: unknown key")
    assert "Traceback" not in done.stderr


def test_a_bus_that_cannot_be_opened_is_named(tmp_path: Path) -> None:
    """This machine has no kernel CAN (docs/can.md): the example's socketcan can0 cannot be opened."""
    path = write(tmp_path, ("", ""))
    done = run_core(path)
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith(
        f"lead-core: configuration error: {path}: drives.can: cannot open the CAN bus")
    assert "Traceback" not in done.stderr and done.stderr.count("\n") == 1


def test_device_clocks_map_onto_the_encoder_clock() -> None:
    tb = TimeBase()
    assert tb.to_master("imu", 100.0) is None  # no master time yet: dropped and counted
    assert tb.unmapped == {"imu": 1}
    assert tb.to_master("encoders", 5.0) == 5.0
    assert tb.to_master("encoders", 5.004) == 5.004
    assert tb.to_master("imu", 100.01) == pytest.approx(5.004)  # first sample: the newest master time
    assert tb.to_master("imu", 100.02) == pytest.approx(5.014)  # then the device's own steps, unchanged
    assert tb.to_master("encoders", 7.0) == 7.0
    assert tb.to_master("imu", 100.03) == pytest.approx(5.024)  # not re-anchored by arrival


def minimal(tmp_path: Path, encoders_port: str, can: dict[str, object] | None = None) -> Path:
    """Only the required tables; by default the drives on an in-process python-can bus (nobody else)."""
    p = tmp_path / "minimal.toml"
    can = can or {"interface": "virtual", "channel": "t"}
    p.write_text(toml({"encoders": {"model": "mae2-board-v1", "port": encoders_port},
                       "drives": {"eds": str(EDS_PATH), "can": can}}))
    return p


def test_a_port_that_cannot_be_opened_is_named(tmp_path: Path) -> None:
    done = run_core(minimal(tmp_path, "/dev/nonexistent-encoders"))
    assert done.returncode == 1
    assert done.stderr.startswith("lead-core: encoders.port = '/dev/nonexistent-encoders': cannot open")
    assert "Traceback" not in done.stderr


def test_a_device_that_does_not_answer_is_named(tmp_path: Path) -> None:
    """A pty with nobody behind it: the board never answers IDENTIFY."""
    master, slave = os.openpty()
    try:
        done = run_core(minimal(tmp_path, os.ttyname(slave)))
    finally:
        os.close(master)
        os.close(slave)
    assert done.returncode == 1
    assert done.stderr.strip() == \
        "lead-core: encoders: BoardError: no answer of type 0x02 from the encoder board"


@pytest.mark.parametrize("edit,key", [
    (("heartbeat_timeout = 0.2", "heartbeat_timeout = inf"), "drives.heartbeat_timeout"),
    (("heartbeat_timeout = 0.2", "heartbeat_timeout = 1e308"), "drives.heartbeat_timeout"),
    (("heartbeat_timeout = 0.2", "heartbeat_timeout = 0.04"), "drives.heartbeat_timeout"),  # < 50 ms
    (("feedback_cycles = 5", "feedback_cycles = 9223372036854775807"), "drives.feedback_cycles"),
])
def test_the_drive_watchdogs_cannot_be_switched_off(tmp_path: Path, edit: tuple[str, str], key: str) -> None:
    """Checked before the bus is opened (the example's socketcan bus does not exist here)."""
    c = app_config.load(write(tmp_path, edit))
    with pytest.raises(ConfigError) as exc:
        DifferentialDrives.from_config(c.drives, c.description)
    assert (exc.value.file, exc.value.key) == (str(tmp_path / "core.toml"), key)


@pytest.mark.parametrize("edit,key", [
    (("speed_gain = 1.0", "speed_gain = inf"), "controller.speed_gain"),
    (("turn_gain = 1.5", "turn_gain = inf"), "controller.turn_gain"),
    (("turn_gain = 1.5", "turn_gain = 1e300"), "controller.turn_gain"),
    (("reply_reads = 200", "reply_reads = 9223372036854775807"), "laser.reply_reads"),
    (("baudrate = 115200", "baudrate = 9223372036854775807"), "imu.baudrate"),
])
def test_every_number_is_finite_and_in_range(tmp_path: Path, edit: tuple[str, str], key: str) -> None:
    with pytest.raises(ConfigError) as exc:
        app_config.load(write(tmp_path, edit))
    assert exc.value.key == key


def bad_eds(tmp_path: Path, kind: str) -> Path:
    text = EDS_PATH.read_text()
    eds = tmp_path / "drive.eds"
    if kind == "latin-1":  # one byte that is not UTF-8, in a comment
        eds.write_bytes(text.replace("[DeviceInfo]", "; caf\xe9\n[DeviceInfo]").encode("latin-1"))
    else:  # a bit rate far outside CAN's
        eds.write_text(text.replace("[DeviceInfo]", "[DeviceComissioning]\nBaudrate=9223372036854775807\n\n"
                                                    "[DeviceInfo]"))
    return eds


@pytest.mark.parametrize("kind,problem", [
    ("latin-1", "not UTF-8 text (byte 0xE9 on line"),
    ("baudrate", "[DeviceComissioning] Baudrate: 9223372036854775807 kbit/s is outside"),
])
def test_a_bad_eds_is_a_configuration_error_naming_the_key(tmp_path: Path, kind: str, problem: str) -> None:
    eds = bad_eds(tmp_path, kind)
    path = write(tmp_path, (f'eds = "{EDS_PATH}"', f'eds = "{eds}"'))
    done = run_core(path)
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith(f"lead-core: configuration error: {path}: drives.eds: {eds}: {problem}")
    assert done.stderr.count("\n") == 1


def test_files_the_configuration_names_are_checked(tmp_path: Path) -> None:
    (tmp_path / "maps").mkdir()
    (tmp_path / "robot.toml").mkdir()
    for edit, file in [(('# map = "landmarks.toml"', 'map = "maps"'), tmp_path / "maps"),
                       (('description = "default"', 'description = "robot.toml"'), tmp_path / "robot.toml")]:
        with pytest.raises(ConfigError) as exc:
            app_config.load(write(tmp_path, edit))
        assert (exc.value.file, exc.value.key, exc.value.problem) == (str(file), "<file>",
                                                                      "a directory, not a file")


@pytest.mark.parametrize("kind", ["directory", "fifo", "latin-1"])
def test_the_entry_point_refuses_a_config_that_is_no_utf8_file(tmp_path: Path, kind: str) -> None:
    """A FIFO used to hang the core (waiting for a writer); a directory or a non-UTF-8 byte in a comment
    was a traceback."""
    path = tmp_path / "core.toml"
    if kind == "directory":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)
    else:
        path.write_bytes(example_text().replace("# The core's", "# The core\xb4s", 1).encode("latin-1"))
    done = run_core(path)
    assert done.returncode == 2
    problem = {"directory": "a directory, not a file", "fifo": "not a regular file",
               "latin-1": "not UTF-8 text (byte 0xB4 on line 1)"}[kind]
    assert done.stderr == f"lead-core: configuration error: {path}: <file>: {problem}\n"
