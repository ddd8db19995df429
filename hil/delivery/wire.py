"""The delivery worker's wire: framed messages both ways on one Unix stream socket, a file descriptor
with a message by SCM_RIGHTS. A stream, not SEQPACKET: a 640x480 depth frame (600 KB) is more than one
datagram may hold (the socket's send buffer)."""

from __future__ import annotations

import socket
import struct
from collections import deque
from dataclasses import dataclass
from enum import IntEnum

HEADER = struct.Struct("=IBBHd")  # payload bytes, op, fds attached (0 or 1), target, deadline
CHUNK = 1 << 18  # bytes read at a time
MAX_FDS = 16  # descriptors one read may bring (each PLUG or OPEN brings at most one)


class Op(IntEnum):
    OPEN = 1  # rig -> worker: a new target (payload: its hil.delivery.sink.SinkSpec, pickled), its fd if any
    PLUG = 2  # the target's fd from now on (attached), or none (its host went away)
    CLOSE = 3  # the transport is closed: the worker closes its copy; later writes to it fail
    SUBMIT = 4  # write the payload to the target at the deadline
    FLUSH = 5  # answer REPORT once everything submitted is written
    FINISH = 6  # FLUSH, and what still waits on a socket counts as lost: the rig closes the wire next
    HELLO = 7  # worker -> rig, once: why SCHED_FIFO was refused ("" when the worker runs under it)
    FAILED = 8  # a write failed (payload: what, as text); sent for the first failure between REPORTs
    REPORT = 9  # lateness since the last report, bytes lost per target, failures (payload pickled)


@dataclass
class Message:
    op: Op
    target: int = 0
    deadline: float = 0.0
    payload: bytes = b""
    fd: int | None = None  # the receiver's own descriptor (it closes it)


class Wire:
    """One end of the socket pair. Both ends block on send; `receive` blocks until something arrives."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self._buf = bytearray()
        self._fds: deque[int] = deque()  # received, not yet handed out with their message

    def send(self, msg: Message) -> None:
        head = HEADER.pack(len(msg.payload), msg.op, msg.fd is not None, msg.target, msg.deadline)
        parts = [head, msg.payload]
        sent = self.sock.sendmsg(parts) if msg.fd is None else socket.send_fds(self.sock, parts, [msg.fd])
        if sent < len(head):  # a stream may take part of a message (the peer is busy): the rest follows
            self.sock.sendall(head[sent:])
            sent = len(head)
        if sent < len(head) + len(msg.payload):
            self.sock.sendall(memoryview(msg.payload)[sent - len(head):])

    def receive(self) -> list[Message] | None:
        """The whole messages that have arrived (maybe none yet); None at EOF (the peer closed or died)."""
        data, fds, flags, _ = socket.recv_fds(self.sock, CHUNK, MAX_FDS)
        self._fds.extend(fds)
        if flags & socket.MSG_CTRUNC:
            raise OSError("delivery wire: file descriptors lost (MSG_CTRUNC)")
        if not data:
            return None
        self._buf += data
        out, at = [], 0
        while len(self._buf) - at >= HEADER.size:
            n, op, nfds, target, deadline = HEADER.unpack_from(self._buf, at)
            end = at + HEADER.size + n
            if len(self._buf) < end:
                break
            fd = self._fds.popleft() if nfds else None  # its bytes came with the message's first byte
            out.append(Message(Op(op), target, deadline, bytes(self._buf[at + HEADER.size:end]), fd))
            at = end
        del self._buf[:at]
        return out
