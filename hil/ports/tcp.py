"""A TCP byte transport for the emulators of Ethernet devices (the UTM-30LX-EW's SCIP port).

It listens on one address and serves one host at a time, with the read/write/fileno shape of
`hil.ports.pty.PtyPort`, so `hil.realtime.run_serial_realtime` drives it unchanged.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import socket
import struct
import termios
from typing import TYPE_CHECKING

from hil.delivery.sink import SinkSpec
from hil.ports.port import Port

if TYPE_CHECKING:  # a transport is handed its worker; it never starts one
    from hil.delivery.process import DeliveryProcess, Outlet

DEFAULT_PORT = 10940  # the UTM-30LX-EW's SCIP port


class ListenError(OSError):
    """The listening socket could not be made (the port in use, no such address); says which and why."""


class TcpPort(Port):
    """A listening socket; `fileno()` is the connected host's socket, or the listener while none is.

    Bytes written while no host is connected are lost and counted (`tx_dropped`), as from a sensor
    whose host is unplugged. Bytes a connected host does not take at once wait in `max_pending`.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, *,
                 max_pending: int = 1 << 20) -> None:
        super().__init__()
        try:
            self._listener = socket.create_server((host, port), backlog=1)
        except OSError as exc:  # create_server's message repeats the address: the plain reason only
            why = os.strerror(exc.errno) if exc.errno else str(exc)
            raise ListenError(f"cannot listen on TCP {host}:{port}: {why}") from None
        except OverflowError:
            raise ListenError(f"cannot listen on TCP {host}:{port}: no such port") from None
        self._listener.setblocking(False)
        self._client: socket.socket | None = None
        self._pending = bytearray()
        self.max_pending = max_pending
        self.connections = 0
        self.outlet: Outlet | None = None  # real time: a delivery worker writes to the host

    def deliver_by(self, worker: DeliveryProcess) -> Outlet:
        """From now on `worker` writes what goes to the host, as `write` does (its bytes waiting there);
        each host's connection is handed to it when accepted."""
        spec = SinkSpec("tcp {}:{}".format(*self.address), socket=True, max_pending=self.max_pending)
        self.outlet = worker.outlet(spec, None if self._client is None else self._client.fileno(), self)
        return self.outlet

    @property
    def address(self) -> tuple[str, int]:
        host, port = self._listener.getsockname()[:2]
        return host, port

    @property
    def connected(self) -> bool:
        return self._client is not None

    def fileno(self) -> int:
        return (self._client or self._listener).fileno()

    def _accept(self) -> None:
        try:
            client, _ = self._listener.accept()
        except BlockingIOError:
            return
        client.setblocking(False)
        client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._client = client
        self.connections += 1
        if self.outlet is not None:
            self.outlet.plug(client.fileno())

    def _hang_up(self) -> None:
        if self._client is not None:
            self._client.close()
            if self.outlet is not None:
                self.outlet.plug(None)
        self._client = None
        self.tx_dropped += len(self._pending)
        self._pending.clear()

    def read(self, limit: int = 65536) -> bytes:
        """Whatever the host has sent so far (never blocks); accepts a waiting host first."""
        if self._client is None:
            self._accept()
            return b""
        self._flush()
        try:
            data = self._client.recv(limit)
        except BlockingIOError:
            return b""
        except OSError:
            data = b""
        if not data:  # the host hung up: wait for the next one
            self._hang_up()
        return data

    def write(self, data: bytes) -> int:
        if self._client is None:
            self._accept()
        if self._client is None:
            self.tx_dropped += len(data)
            return 0
        room = self.max_pending - len(self._pending)
        self._pending += data[:room]
        self.tx_dropped += max(0, len(data) - room)
        self._flush()
        return min(len(data), room)

    def _flush(self) -> None:
        if self._client is None or not self._pending:
            return
        try:
            n = self._client.send(self._pending)
        except BlockingIOError:
            return
        except OSError:
            self._hang_up()
            return
        del self._pending[:n]

    def unread(self) -> int:
        """Bytes not yet sent or not yet acknowledged by the host's kernel (SIOCOUTQ): an upper bound of
        what the host has still to read is not visible over TCP, so this is the best a rig can see."""
        if self._client is None:
            return 0
        try:
            outq = int(struct.unpack("i", fcntl.ioctl(self._client.fileno(), termios.TIOCOUTQ, b"\0" * 4))[0])
        except OSError:
            outq = 0
        return len(self._pending) + outq

    def close(self) -> None:
        self._hang_up()
        if self.outlet is not None:
            self.outlet.close()
        with contextlib.suppress(OSError):
            self._listener.close()
