"""Stand-in hosts for runs without the core (`lead-hil run --start-streams`, the rig's tests): the
command that starts each device's stream, as its driver would send it, written into the rig's ports
before the run starts (so a lockstep run sees it at its first step, every time), and a reader that keeps
the Kinect's socket drained. The MTi and the encoder board stream by themselves."""

from __future__ import annotations

import os
import socket
import threading
from pathlib import Path

from core.protocols import stargazer as sg
from firmware_emulators.kinect_wire import Mode, encode_mode

LASER_MD = b"MD0000108001000\n"  # steps 0..1080, no grouping, every scan, until QT


def write_to_pty(path: str, data: bytes) -> None:
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
    try:
        os.write(fd, data)
    finally:
        os.close(fd)


class KinectHost:
    """Asks the emulated Kinect for 320x240 at 30 fps and reads (and drops) what it sends."""

    def __init__(self, path: str | Path) -> None:
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.sock.connect(str(path))
        self.sock.sendall(encode_mode(Mode(320, 240, 30)))
        self.received = 0
        self._thread = threading.Thread(target=self._drain, daemon=True)
        self._thread.start()

    def _drain(self) -> None:
        while True:
            try:
                data = self.sock.recv(1 << 20)
            except OSError:
                return
            if not data:
                return
            self.received += len(data)

    def close(self) -> None:
        self.sock.close()


def start_streams(where: dict[str, str]) -> KinectHost | None:
    """Start the laser's and the StarGazer's streams and connect a Kinect host (`where`: device name ->
    the rig's port for it)."""
    if "laser" in where:
        write_to_pty(where["laser"], LASER_MD)
    if "stargazer" in where:
        write_to_pty(where["stargazer"], sg.command("CalcStart"))
    return KinectHost(where["kinect"]) if "kinect" in where else None
