"""The delivery worker, `python -m hil.delivery.worker FD SPIN PRIORITY KEEP` (started by
hil.delivery.process): a process of its own that writes each emission on its transport at its deadline,
so no lock of the rig's (the GIL, held for ms by a depth render or a physics step) delays a write.

Single-threaded: it waits in select() on its control socket (and on sockets with bytes waiting) until
SPIN before the earliest deadline, so an earlier deadline arriving wakes it; then it spins to the deadline
(hil.delivery.timing.wait_until) and writes. It exits at EOF: the rig closed its end, or died.
"""

from __future__ import annotations

import heapq
import itertools
import pickle
import select
import signal
import socket
import sys
import time
from array import array
from collections import deque

from hil.delivery.sink import Sink
from hil.delivery.timing import realtime_priority, wait_until
from hil.delivery.wire import Message, Op, Wire


class Worker:
    def __init__(self, wire: Wire, spin: float, keep: int) -> None:
        self.wire, self.spin = wire, spin
        self.heap: list[tuple[float, int, int, bytes]] = []  # (deadline, submission order, target, data)
        self._seq = itertools.count()
        self.sinks: dict[int, Sink] = {}
        self.lateness: deque[float] = deque(maxlen=keep)  # s each write left after its deadline
        self.failed = 0  # writes that failed since the last report
        self.error = ""  # the first of them
        self.flushing = False
        self.finishing = False

    def serve(self) -> None:
        while True:
            waiting = [s.fd for s in self.sinks.values() if s.pending and s.fd is not None]
            ready, writable, _ = select.select([self.wire.sock], waiting, [], self._timeout())
            if ready:
                messages = self.wire.receive()
                if messages is None:
                    return
                for msg in messages:
                    self._take(msg)
            now = time.monotonic()
            for sink in list(self.sinks.values()):
                if sink.fd in writable:
                    sink.send_pending(now)
                end = sink.stall_end()
                if end is not None and now >= end:
                    sink.hang_up()
            self._write_due()
            if self.flushing and not self.heap:
                self._report()

    def _timeout(self) -> float | None:
        ends = [e for e in (s.stall_end() for s in self.sinks.values()) if e is not None]
        if self.heap:
            ends.append(self.heap[0][0] - self.spin)
        return max(0.0, min(ends) - time.monotonic()) if ends else None

    def _take(self, msg: Message) -> None:
        if msg.op == Op.SUBMIT:
            heapq.heappush(self.heap, (msg.deadline, next(self._seq), msg.target, msg.payload))
        elif msg.op == Op.OPEN:
            self.sinks[msg.target] = Sink(pickle.loads(msg.payload), msg.fd)
        elif msg.op == Op.PLUG:
            self.sinks[msg.target].plug(msg.fd)
        elif msg.op == Op.CLOSE:
            self.sinks[msg.target].close()
        elif msg.op in (Op.FLUSH, Op.FINISH):
            self.flushing, self.finishing = True, msg.op == Op.FINISH

    def _write_due(self) -> None:
        while self.heap and self.heap[0][0] - time.monotonic() <= self.spin:
            deadline, _, target, data = heapq.heappop(self.heap)
            wait_until(deadline, self.spin)
            now = time.monotonic()
            self.lateness.append(now - deadline)
            try:
                self.sinks[target].write(data, now)
            except OSError as exc:
                self._fail(str(exc))

    def _fail(self, what: str) -> None:
        if not self.failed:  # the rig hears of the first at once; of all of them in the report
            self.wire.send(Message(Op.FAILED, payload=what.encode()))
            self.error = what
        self.failed += 1

    def _report(self) -> None:
        for sink in self.sinks.values():
            if self.finishing:
                sink.lose_pending()
        report = {"lateness": array("d", self.lateness).tobytes(), "failed": self.failed,
                  "error": self.error, "dropped": {t: s.tx_dropped for t, s in self.sinks.items()}}
        self.wire.send(Message(Op.REPORT, payload=pickle.dumps(report)))
        for sink in self.sinks.values():
            sink.tx_dropped = 0
        self.lateness.clear()
        self.failed, self.error, self.flushing = 0, "", False


def main(argv: list[str]) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the rig's to handle: it then closes the wire
    fd, spin, priority, keep = int(argv[1]), float(argv[2]), argv[3], int(argv[4])
    wire = Wire(socket.socket(fileno=fd))
    why = "not asked for" if priority == "none" else realtime_priority(int(priority))
    wire.send(Message(Op.HELLO, payload=(why or "").encode()))
    Worker(wire, spin, keep).serve()


if __name__ == "__main__":
    main(sys.argv)
