"""Stand-in hosts for runs without the core (`lead-hil run --start-streams`, the rig's tests): the
command that starts each device's stream, as its driver would send it, written into the rig's ports
before the run starts (so a lockstep run sees it at its first step, every time), and a reader that keeps
the Kinect's socket drained. The MTi and the encoder board stream by themselves."""

from __future__ import annotations

import os
import socket
import threading
from dataclasses import dataclass, field

from core.protocols import stargazer as sg
from firmware_emulators.kinect_wire import Mode, encode_mode

LASER_MD = b"MD0000108001000\n"  # steps 0..1080, no grouping, every scan, until QT
KINECT_MODE = Mode(320, 240, 30)


def write_to_pty(path: str, data: bytes) -> None:
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
    try:
        os.write(fd, data)
    finally:
        os.close(fd)


class SocketHost:
    """A host on a stream socket (the Kinect's Unix socket, the laser's TCP port): sends the command that
    starts the stream, then reads (and drops) what the device sends, so the rig never waits on it."""

    def __init__(self, sock: socket.socket, start: bytes) -> None:
        self.sock = sock
        self.sock.sendall(start)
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


@dataclass
class StreamHosts:
    sockets: list[SocketHost] = field(default_factory=list)

    def close(self) -> None:
        for host in self.sockets:
            host.close()


def _unix(path: str) -> socket.socket:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.connect(path)
    return sock


def start_streams(where: dict[str, str], kinect: Mode = KINECT_MODE) -> StreamHosts:
    """Start the laser's and the StarGazer's streams and the Kinect's in `kinect`'s mode (`where`: device
    name -> the rig's port for it, as `Rig.ports()` gives)."""
    hosts = StreamHosts()
    if "laser" in where:
        if where["laser"].startswith("socket://"):
            host, port = where["laser"].removeprefix("socket://").rsplit(":", 1)
            hosts.sockets.append(SocketHost(socket.create_connection((host, int(port))), LASER_MD))
        else:
            write_to_pty(where["laser"], LASER_MD)
    if "stargazer" in where:
        write_to_pty(where["stargazer"], sg.command("CalcStart"))
    if "kinect" in where:
        hosts.sockets.append(SocketHost(_unix(where["kinect"]), encode_mode(kinect)))
    return hosts
