"""Bench runners for `lead-hil emulate DEVICE`. A module here defines DEVICE (its name on the command
line), HELP, `add_arguments(parser)` and `run(args) -> int`; `serve_serial_on_pty` (or, for an Ethernet
device, `serve_serial_on_tcp`) does the rest for a serial device."""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from firmware_emulators.serial_device import SerialDevice
from hil.ports.port import Port
from hil.ports.pty import PtyPort
from hil.ports.tcp import TcpPort
from hil.realtime import run_serial_realtime


def _serve(device: SerialDevice[Any], truth: Callable[[float], Any], port: Port, where: str,
           name: str) -> int:
    """Run `device` on `port` until SIGINT/SIGTERM, after printing where a host should connect."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    print(f"{name} emulator on {where}", flush=True)
    run_serial_realtime(device, port, truth, stop)
    dropped = port.tx_dropped
    if dropped:
        print(f"{name}: {dropped} bytes were not read by any host", file=sys.stderr)
    return 0


def serve_serial_on_pty(device: SerialDevice[Any], truth: Callable[[float], Any],
                        link: str | Path | None, name: str) -> int:
    """Run `device` on a fresh pty until SIGINT/SIGTERM; print the path a host should open."""
    with PtyPort(link) as port:
        where = f"{port.slave_path}" + (f" (linked as {port.link})" if port.link else "")
        return _serve(device, truth, port, where, name)


def serve_serial_on_tcp(device: SerialDevice[Any], truth: Callable[[float], Any], host: str, port: int,
                        name: str) -> int:
    """Run `device` behind a TCP listener on host:port (0 = any free port); print the address."""
    with TcpPort(host, port) as tcp:
        bound_host, bound_port = tcp.address
        return _serve(device, truth, tcp, f"tcp {bound_host}:{bound_port}", name)
