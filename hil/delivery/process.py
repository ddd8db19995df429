"""The rig's side of a delivery worker (hil.delivery.worker): a child process that puts each emission on
its transport at the wall time of its device time, so a loop running ahead of the wall clock keeps the
device's timing even when it holds the GIL for ms (a depth frame, physics).

A transport hands the worker its write end as an `Outlet` (`deliver_by`): the descriptor goes over by
SCM_RIGHTS, at once for a pty, and for a socket each time a host's connection is accepted (None when it
goes). The worker is started with subprocess, not multiprocessing: a bare `python -m` re-imports nothing
of the caller's __main__ (numpy, the world) and its control socket is the one descriptor it inherits.
"""

from __future__ import annotations

import contextlib
import pickle
import select
import socket
import subprocess
import sys
import time
from array import array
from collections import deque
from typing import Protocol

from hil.child_env import checkout_env
from hil.delivery.sink import SinkSpec
from hil.delivery.timing import PRIORITY, SPIN
from hil.delivery.wire import Message, Op, Wire
from hil.peer_died import PeerDied, how_it_ended

EXIT_WAIT = 5.0  # s the worker has to exit once its wire is closed

_refused: list[str] = []  # why SCHED_FIFO was refused, said once per process


class Counted(Protocol):
    tx_dropped: int


class Outlet:
    """One transport's write end in a worker. What the worker lost of its bytes is added to the
    transport's `tx_dropped` at each flush and at close."""

    def __init__(self, worker: DeliveryProcess, target: int, counts: Counted) -> None:
        self.worker, self.target, self.counts = worker, target, counts

    def plug(self, fd: int | None) -> None:
        """The transport's descriptor from now on (a host's new connection), or None (no host)."""
        self.worker._control(Message(Op.PLUG, self.target, fd=fd))

    def close(self) -> None:
        """The transport is closed: the worker lets its copy go, and a later write to it fails."""
        with contextlib.suppress(RuntimeError):  # a worker that is gone holds no copy
            self.worker._control(Message(Op.CLOSE, self.target))


class DeliveryProcess:
    """One worker process. `submit(deadline, outlet, data)` has it write `data` to `outlet` at
    time.monotonic() == deadline (in deadline order; ties in submission order), or at once when the
    deadline has passed. Used from one thread."""

    def __init__(self, name: str = "delivery", *, spin: float = SPIN, priority: int | None = PRIORITY,
                 keep: int = 100_000) -> None:
        self.name = name
        self.lateness: deque[float] = deque(maxlen=keep)  # s each write left after its deadline
        self.handed_late = 0  # submitted when its deadline had passed (the loop fell behind its lead)
        self._outlets: list[Outlet] = []
        self._raised = False  # the worker's FAILED since its last report has been raised
        self._inbox: deque[Message] = deque()  # received, not yet handled
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        env = checkout_env()
        with theirs:
            self.proc: subprocess.Popen[bytes] | None = subprocess.Popen(
                # -S: the worker needs only the standard library, and site (the venv's finders) costs
                # tens of ms at every start
                [sys.executable, "-S", "-m", "hil.delivery.worker", str(theirs.fileno()), repr(spin),
                 "none" if priority is None else str(priority), str(keep)],
                pass_fds=[theirs.fileno()], stdin=subprocess.DEVNULL, env=env)
        self._wire = Wire(ours)
        self._poll = select.poll()
        self._poll.register(ours, select.POLLIN)
        try:
            why = self._next().payload.decode()  # HELLO
        except BaseException:  # a worker that could not start (its error is on stderr)
            self._end()
            raise
        self.fifo = not why  # the worker runs under SCHED_FIFO
        if why and priority is not None and not _refused:
            _refused.append(why)
            print(f"hil.delivery.timing: SCHED_FIFO refused ({why}); writing at ordinary priority, so device "
                  "timing is only as good as this machine's scheduler", file=sys.stderr)

    @property
    def pid(self) -> int | None:
        return None if self.proc is None else self.proc.pid

    def outlet(self, spec: SinkSpec, fd: int | None, counts: Counted) -> Outlet:
        """A new write end: `fd` (None: no host yet) written to as `spec` says."""
        out = Outlet(self, len(self._outlets), counts)
        self._outlets.append(out)
        self._control(Message(Op.OPEN, out.target, payload=pickle.dumps(spec), fd=fd))
        return out

    def submit(self, deadline: float, outlet: Outlet, data: bytes) -> None:
        self._check()
        if deadline < time.monotonic():
            self.handed_late += 1
        self._send(Message(Op.SUBMIT, outlet.target, deadline, data))

    def flush(self) -> None:
        """Wait until everything submitted has been written (each at its time)."""
        self._send(Message(Op.FLUSH))
        self._report()

    def close(self) -> None:
        """Write what is pending (at its time), then end the worker: bytes still waiting for a host
        are counted as lost."""
        if self.proc is None:
            return
        try:
            if self.proc.poll() is None:
                self._send(Message(Op.FINISH))
                self._report()
        finally:
            self._end()

    def _end(self) -> None:
        """Close the wire: the worker exits at its EOF."""
        proc, self.proc = self.proc, None
        self._wire.sock.close()
        if proc is not None:
            try:
                proc.wait(EXIT_WAIT)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()

    def _control(self, msg: Message) -> None:
        if self.proc is not None:  # after close, a transport that goes on (plugs, closes) has no worker
            self._send(msg)

    def _send(self, msg: Message) -> None:
        try:
            self._wire.send(msg)
        except OSError as exc:
            raise self.ended() from exc

    def ended(self) -> PeerDied:
        """The error for a worker that has gone: how it ended, once it has (its wire is closed)."""
        status = None
        if self.proc is not None:
            with contextlib.suppress(subprocess.TimeoutExpired):
                status = self.proc.wait(EXIT_WAIT)
        how = "" if status is None else f" ({how_it_ended(status)})"
        return PeerDied(f"the delivery worker of the {self.name} ended mid-run{how}")

    def _check(self) -> None:
        """Raise at once what the worker has said since (a failed write), or that it has gone."""
        while self._inbox or self._poll.poll(0):
            msg = self._next()
            if msg.op == Op.FAILED:
                self._raised = True
                raise RuntimeError(f"{self.name}: a write failed ({msg.payload.decode()})")

    def _next(self) -> Message:
        while not self._inbox:
            messages = self._wire.receive()
            if messages is None:
                raise self.ended()
            self._inbox.extend(messages)
        return self._inbox.popleft()

    def _report(self) -> None:
        while (msg := self._next()).op != Op.REPORT:
            pass  # a FAILED not yet raised: the report counts it
        report = pickle.loads(msg.payload)
        self.lateness.extend(array("d", report["lateness"]))
        for target, lost in report["dropped"].items():
            self._outlets[target].counts.tx_dropped += lost
        raised, self._raised = self._raised, False
        if report["failed"] > raised:
            more = f"; {report['failed'] - 1} more" if report["failed"] > 1 else ""
            raise RuntimeError(f"{self.name}: a write failed ({report['error']}{more})")

    def __enter__(self) -> DeliveryProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

