"""How the delivery worker writes to one transport: as the transport's own `write` does in lockstep.

- A pty (hil.ports.pty, `socket=False`): non-blocking; what the pty cannot take now is lost and counted; a
  failed write is an error (reported to the rig).
- A socket (hil.ports.tcp, hil.ports.unix_socket): what the host's kernel cannot take waits, at most
  `max_pending` bytes (None: no bound; beyond, lost and counted), and leaves when the socket is writable;
  with no host connected, bytes are lost and counted; a failed send, or a host that takes nothing for
  `stall` s, hangs up (shutdown: the host and the rig's read see the connection end) and what waited is lost.

The worker never blocks on a host: each send is MSG_DONTWAIT, which leaves the descriptor's flags (shared
with the rig's copy) alone.
"""

from __future__ import annotations

import contextlib
import os
import socket
from dataclasses import dataclass


@dataclass(frozen=True)
class SinkSpec:
    name: str  # in error messages
    socket: bool = False
    max_pending: int | None = 0
    stall: float | None = None


class Sink:
    def __init__(self, spec: SinkSpec, fd: int | None) -> None:
        self.spec = spec
        self.fd: int | None = None
        self._sock: socket.socket | None = None
        self.pending = bytearray()
        self.since = 0.0  # time.monotonic() of the last progress while bytes wait
        self.tx_dropped = 0  # not yet reported
        self.closed = False
        self.plug(fd)

    def plug(self, fd: int | None) -> None:
        """Write to `fd` (the worker's own copy) from now on, or to no host."""
        self._unplug()
        self.fd = fd
        if fd is not None and self.spec.socket:
            self._sock = socket.socket(fileno=fd)

    def close(self) -> None:
        self._unplug()
        self.closed = True

    def write(self, data: bytes, now: float) -> None:
        if self.closed:
            raise OSError(f"{self.spec.name}: the transport is closed")
        if self.fd is None:
            self.tx_dropped += len(data)
        elif self._sock is None:
            try:
                n = os.write(self.fd, data)
            except BlockingIOError:
                n = 0
            self.tx_dropped += len(data) - n
        else:
            cap = self.spec.max_pending
            room = len(data) if cap is None else max(0, cap - len(self.pending))
            if not self.pending:
                self.since = now
            self.pending += data[:room]
            self.tx_dropped += len(data) - min(room, len(data))
            self.send_pending(now)

    def send_pending(self, now: float) -> None:
        """Send what waits, as much as the host's kernel takes now (the socket is writable, or may be)."""
        if self._sock is None or not self.pending:
            return
        try:
            n = self._sock.send(self.pending, socket.MSG_DONTWAIT)
        except BlockingIOError:
            n = 0
        except OSError:
            self.hang_up()
            return
        if n:
            del self.pending[:n]
            self.since = now

    def stall_end(self) -> float | None:
        """When a host that takes nothing more is hung up on (None: never, or nothing waits)."""
        if self.spec.stall is None or not self.pending:
            return None
        return self.since + self.spec.stall

    def hang_up(self) -> None:
        if self._sock is not None:
            with contextlib.suppress(OSError):
                self._sock.shutdown(socket.SHUT_RDWR)
        self._unplug()

    def lose_pending(self) -> None:
        self.tx_dropped += len(self.pending)
        self.pending.clear()

    def _unplug(self) -> None:
        self.lose_pending()
        if self._sock is not None:
            self._sock.close()  # closes self.fd
        elif self.fd is not None:
            with contextlib.suppress(OSError):
                os.close(self.fd)
        self.fd, self._sock = None, None
