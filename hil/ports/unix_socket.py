"""A byte transport on a Unix stream socket: the harness listens, one host (a driver plugin) connects.

Like hil.ports.pty.PtyPort for serial devices: the emulator reads what the host sent and writes its output;
a host that reconnects replaces the previous one, and output with no host attached is counted as lost.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import select
import socket
import struct
import termios
from pathlib import Path
from typing import TYPE_CHECKING

from hil.delivery.sink import SinkSpec
from hil.ports.port import Port

if TYPE_CHECKING:  # a transport is handed its worker; it never starts one
    from hil.delivery.process import DeliveryProcess, Outlet


class UnixSocketServer(Port):
    def __init__(self, path: str | Path, *, send_timeout: float = 1.0) -> None:
        super().__init__()
        self.path = Path(path)
        if self.path.is_socket():  # an old socket is replaced; anything else makes bind fail, untouched
            self.path.unlink()
        self._listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._listener.bind(str(self.path))
        self._listener.listen(1)
        self._listener.setblocking(False)
        self._client: socket.socket | None = None
        # read() runs every harness step: one poll of both sockets is about 1 us, where a failing accept
        # and recv (two exceptions) cost 8 us
        self._poll = select.poll()
        self._poll.register(self._listener, select.POLLIN)
        self._send_timeout = send_timeout
        self.connections = 0
        self.outlet: Outlet | None = None  # real time: a delivery worker writes to the host

    def deliver_by(self, worker: DeliveryProcess) -> Outlet:
        """From now on `worker` writes what goes to the host, as `write` does: a frame waits for a slow
        host, and one that takes nothing for the send timeout is let go; each host's connection is
        handed to it when accepted (by `read`)."""
        spec = SinkSpec(str(self.path), socket=True, max_pending=None, stall=self._send_timeout)
        self.outlet = worker.outlet(spec, None if self._client is None else self._client.fileno(), self)
        return self.outlet

    @property
    def connected(self) -> bool:
        return self._client is not None

    def fileno(self) -> int:
        """What to select() on for readability: the host once connected, else the listener."""
        return self._client.fileno() if self._client is not None else self._listener.fileno()

    def _accept(self) -> None:
        try:
            client, _ = self._listener.accept()
        except BlockingIOError:
            return
        self._drop()
        # Blocking at the Python level (recv uses MSG_DONTWAIT), bounded by the kernel's send timeout so a
        # host that stops reading cannot stall the harness.
        client.setblocking(True)
        sec = int(self._send_timeout)
        client.setsockopt(socket.SOL_SOCKET, socket.SO_SNDTIMEO,
                          struct.pack("ll", sec, int((self._send_timeout - sec) * 1e6)))
        self._client = client
        self._poll.register(client, select.POLLIN)
        self.connections += 1
        if self.outlet is not None:
            self.outlet.plug(client.fileno())

    def _drop(self) -> None:
        if self._client is not None:
            self._poll.unregister(self._client)
            self._client.close()
            self._client = None
            if self.outlet is not None:
                self.outlet.plug(None)

    def read(self, limit: int = 65536) -> bytes:
        """Whatever the host has sent so far (never blocks); accepts a waiting host first."""
        ready = {fd for fd, _ in self._poll.poll(0)}
        fresh = self._listener.fileno() in ready
        if fresh:
            self._accept()
        if self._client is None or not (fresh or self._client.fileno() in ready):
            return b""
        try:
            data = self._client.recv(limit, socket.MSG_DONTWAIT)
        except BlockingIOError:
            return b""
        except OSError:
            data = b""
        if not data:  # the host went away
            self._drop()
        return data

    def write(self, data: bytes) -> int:
        """Send all of `data` to the host (a frame is all or nothing); without a host it is lost."""
        self._accept()
        if self._client is None:
            self.tx_dropped += len(data)
            return 0
        try:
            self._client.sendall(data)
        except OSError:
            self.tx_dropped += len(data)
            self._drop()
            return 0
        return len(data)

    def unread(self) -> int:
        """Non-zero while the host has not read everything sent (SIOCOUTQ: the send buffer's use)."""
        if self._client is None:
            return 0
        try:
            return int(struct.unpack("i", fcntl.ioctl(self._client.fileno(), termios.TIOCOUTQ, b"\0" * 4))[0])
        except OSError:
            return 0

    def close(self) -> None:
        self._drop()
        if self.outlet is not None:
            self.outlet.close()
        self._listener.close()
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.path)
