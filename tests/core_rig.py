"""Every device's bench runner as its own process, the CAN hub and the drives, and the core started as
`python -m core --config FILE` on them, as on a bench (no lockstep: the emulators keep real time)."""

from __future__ import annotations

import json
import re
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from conftest import ROOT, lead_hil, project_env
from firmware_emulators.cia402 import EDS_PATH
from hil.openni2_folder import SOCKET_ENV, openni2_folder


@dataclass
class Runner:
    proc: subprocess.Popen[str]
    banner: list[str]

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)


@contextmanager
def runner(args: list[str], lines: int = 1, **env: str) -> Iterator[Runner]:
    proc = subprocess.Popen(lead_hil(*args), env=project_env(**env), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    r = Runner(proc, [])
    try:
        assert proc.stdout is not None
        for _ in range(lines):
            line = proc.stdout.readline()
            if not line:
                err = proc.stderr.read() if proc.stderr else ""
                raise AssertionError(f"{args}: no banner; stderr: {err}")
            r.banner.append(line.strip())
        yield r
    finally:
        r.stop()


def pts(banner: str) -> str:
    m = re.search(r"(/dev/pts/\d+)", banner)
    assert m, banner
    return m.group(1)


@dataclass
class Bench:
    tmp: Path
    runners: dict[str, Runner] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)
    kinect_socket: str = ""


@contextmanager
def bench(tmp: Path) -> Iterator[Bench]:
    """All emulators up; yields the bench with the core's configuration as a dict (not yet written)."""
    b = Bench(tmp)
    sock = tmp / "kinect.sock"
    with ExitStack() as stack:
        hub = stack.enter_context(runner(["can-hub"], lines=2))
        options = json.loads(hub.banner[1].split(":", 1)[1])
        b.runners["hub"] = hub
        b.runners["drives"] = stack.enter_context(runner(["emulate", "drives", "--can", json.dumps(options)]))
        for name, args in (("imu", ["emulate", "mti"]), ("encoders", ["emulate", "encoders"]),
                           ("laser", ["emulate", "laser"]),
                           ("stargazer", ["emulate", "stargazer", "--update-delay", "0.3"])):
            b.runners[name] = stack.enter_context(runner(args))
        b.runners["kinect"] = stack.enter_context(runner(["emulate", "kinect", "--socket", str(sock)]))
        b.kinect_socket = str(sock)
        b.config = {
            "description": "default",
            "imu": {"model": "mti-1g", "port": pts(b.runners["imu"].banner[0])},
            "encoders": {"model": "mae2-board-v1", "port": pts(b.runners["encoders"].banner[0])},
            "laser": {"model": "utm-30lx", "port": pts(b.runners["laser"].banner[0])},
            "stargazer": {"model": "hld1", "port": pts(b.runners["stargazer"].banner[0]), "byte_gap": 0.0},
            "kinect": {"source": "emu://kinect", "openni2": str(openni2_folder())},
            "drives": {"eds": str(EDS_PATH), "heartbeat_timeout": 0.5, "feedback_cycles": 10,
                       "can": options},
            "controller": {"speed_gain": 1.0, "turn_gain": 1.5},
            "timing": {"stream_timeout": 0.5, "startup_timeout": 30.0},
            "telemetry": {"socket": str(tmp / "telemetry.sock"), "mcap": str(tmp / "core.mcap")},
        }
        yield b


def toml(config: dict[str, Any]) -> str:
    """The few TOML forms a core configuration needs (tables of scalars, one level of subtables)."""
    def value(v: Any) -> str:
        return json.dumps(v)  # strings, numbers and booleans are written alike in JSON and TOML

    top = [f"{k} = {value(v)}" for k, v in config.items() if not isinstance(v, dict)]
    out = ["\n".join(top)]
    for name, table in config.items():
        if isinstance(table, dict):
            out.append(f"[{name}]\n" + "\n".join(f"{k} = {value(v)}" for k, v in table.items()
                                                  if not isinstance(v, dict)))
            out += [f"[{name}.{k}]\n" + "\n".join(f"{kk} = {value(vv)}" for kk, vv in v.items())
                    for k, v in table.items() if isinstance(v, dict)]
    return "\n\n".join(out) + "\n"


class Monitor:
    """The telemetry's receiving end: binds the Unix datagram socket the core sends to and reads it in
    a thread. A Unix datagram queue holds only net.unix.max_dgram_qlen (10) datagrams, so a monitor that
    lags loses some (the core counts them): tests check each cycle in the core's MCAP log instead."""

    def __init__(self, path: str) -> None:
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(path)
        self.sock.settimeout(0.1)
        self.messages: list[dict[str, Any]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._receive, daemon=True)
        self._thread.start()

    def _receive(self) -> None:
        while not self._stop.is_set():
            try:
                self.messages.append(json.loads(self.sock.recv(1 << 20)))
            except TimeoutError:
                continue

    def until(self, what: Any, timeout: float) -> dict[str, Any]:
        """Wait until a message satisfies `what`; returns it."""
        end = time.monotonic() + timeout
        seen = 0
        while time.monotonic() < end:
            for m in self.messages[seen:]:
                if what(m):
                    return m
            seen = len(self.messages)
            time.sleep(0.02)
        raise AssertionError(f"no such telemetry within {timeout} s; last: {self.messages[-1:]}")

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self.sock.close()


def core(config_path: Path, kinect_socket: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "core", "--config", str(config_path)], cwd=ROOT,
                            env=project_env(**{SOCKET_ENV: kinect_socket}), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
