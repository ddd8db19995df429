"""The core's reader threads: a device's error is reported and retried (or, while configuring, ends the
start-up), anything else a reader raises is a programming error and reaches the main thread, which
raises it for core.__main__'s last-resort handler instead of retrying it forever."""

from __future__ import annotations

import queue
import threading
from pathlib import Path
from typing import Any

import pytest

from core import app_config
from core.app import CoreApp, ReaderCrashed, StartupError
from core.drivers.hokuyo import LaserError
from core.drivers.serialport import PortError
from core.readers import Crashed, Failed, Fatal, Reader, Ready, Report, Samples
from core.telemetry import Telemetry
from firmware_emulators.cia402 import EDS_PATH


def _reports(out: queue.Queue[Report]) -> list[Report]:
    got = []
    while True:
        try:
            got.append(out.get_nowait())
        except queue.Empty:
            return got


def _reader(setup: Any, poll: Any) -> tuple[Reader, queue.Queue[Report], threading.Event]:
    out: queue.Queue[Report] = queue.Queue()
    stop = threading.Event()
    return Reader("laser", out, stop, setup, poll, dict, 0.01), out, stop


def test_a_programming_error_ends_the_reader_and_is_handed_to_the_main_thread() -> None:
    calls = []

    def poll() -> list[tuple[float, Any]]:
        calls.append(1)
        return [(0.0, None)] + None  # type: ignore[operator]  # a bug: TypeError

    r, out, stop = _reader(lambda: {"steps": [0, 1080]}, poll)
    r.start()
    r.join(2.0)
    stop.set()
    assert not r.is_alive() and len(calls) == 1  # no retry loop around it
    ready, crashed = _reports(out)
    assert ready == Ready("laser", {"steps": [0, 1080]})
    assert isinstance(crashed, Crashed) and isinstance(crashed.error, TypeError)


def test_a_device_error_is_reported_and_the_read_tried_again() -> None:
    answers: list[Any] = [LaserError("no echo"), PortError("the port went away"), [(1.5, "scan")]]

    def poll() -> list[tuple[float, Any]]:
        a = answers.pop(0) if answers else []
        if isinstance(a, Exception):
            raise a
        return a  # type: ignore[no-any-return]

    r, out, stop = _reader(lambda: {}, poll)
    r.start()
    got = [out.get(timeout=2.0) for _ in range(4)]
    stop.set()
    r.join(2.0)
    assert got == [Ready("laser", {}), Failed("laser", "LaserError: no echo"),
                   Failed("laser", "PortError: the port went away"), Samples("laser", [(1.5, "scan")])]


def test_a_device_that_cannot_be_configured_ends_its_reader_with_its_error() -> None:
    def setup() -> dict[str, Any]:
        raise LaserError("QT not acknowledged")

    r, out, _ = _reader(setup, list)
    r.start()
    r.join(2.0)
    assert _reports(out) == [Fatal("laser", "LaserError: QT not acknowledged")]


def _app(tmp_path: Path) -> CoreApp:
    toml = tmp_path / "core.toml"
    toml.write_text(f'[encoders]\nmodel = "mae2-board-v1"\nport = "/dev/null"\n'
                    f'[drives]\neds = "{EDS_PATH}"\n[timing]\nstartup_timeout = 5.0\n')
    return CoreApp(app_config.load(toml), Telemetry(None, None), threading.Event())


def test_a_reader_that_crashes_while_configuring_stops_the_core_with_its_error(tmp_path: Path) -> None:
    app = _app(tmp_path)

    def setup() -> dict[str, Any]:
        return {}["rate_hz"]  # type: ignore[no-any-return]  # a bug: KeyError

    app.readers["laser"] = Reader("laser", app.reports, app.stop_readers, setup, list, dict, 0.01)
    with pytest.raises(ReaderCrashed, match="laser's reader: KeyError") as caught:
        app.configure()
    assert isinstance(caught.value.__cause__, KeyError)


def test_a_device_that_cannot_be_configured_ends_the_start_up(tmp_path: Path) -> None:
    app = _app(tmp_path)

    def setup() -> dict[str, Any]:
        raise LaserError("QT not acknowledged")

    app.readers["laser"] = Reader("laser", app.reports, app.stop_readers, setup, list, dict, 0.01)
    with pytest.raises(StartupError, match="laser: LaserError: QT not acknowledged"):
        app.configure()
