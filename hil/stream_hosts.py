"""Stand-in hosts for runs without the core (`lead-hil run --start-streams`, the rig's tests): each device
writes the command that starts its stream, as its driver would, into the rig's ports before the run
starts (so a lockstep run sees it at its first step, every time; hil.devices.start_streams); a host on a
socket goes on reading, so the rig never waits on it."""

from __future__ import annotations

import os
import socket
import threading
from dataclasses import dataclass, field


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
