"""Bench runners for `lead-hil emulate DEVICE`. A module here defines DEVICE (its name on the command
line), HELP, `add_arguments(parser)` and `run(args) -> int`; `serve_serial_on_pty` does the rest for a
serial device."""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from firmware_emulators.serial_device import SerialDevice
from hil.pty import PtyPort
from hil.realtime import run_serial_realtime


def serve_serial_on_pty(device: SerialDevice[Any], truth: Callable[[float], Any],
                        link: str | Path | None, name: str) -> int:
    """Run `device` on a fresh pty until SIGINT/SIGTERM; print the path a host should open."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with PtyPort(link) as port:
        where = f"{port.slave_path}" + (f" (linked as {port.link})" if port.link else "")
        print(f"{name} emulator on {where}", flush=True)
        run_serial_realtime(device, port, truth, stop)
        if port.tx_dropped:
            print(f"{port.tx_dropped} bytes were not read by any host", file=sys.stderr)
    return 0
