"""A writer thread that puts each emission on its transport at the wall time of its own device time, so
a loop running ahead of the wall clock keeps the device's timing even when one of its steps is slow.

The thread sleeps until just before a deadline, then spins the last fraction (a sleep alone wakes up
late by the scheduler's slack), under SCHED_FIFO when the process may use it: on a loaded machine an
ordinary thread waits for a core for tens of ms in 1 % of its wake-ups (bench/bench_wakeup.py).
"""

from __future__ import annotations

import heapq
import itertools
import os
import sys
import threading
import time
from collections import deque
from collections.abc import Callable

LEAD = 0.02  # s a loop that hands emissions to a Delivery runs ahead of the wall clock (default)
SPIN = 0.0003  # s before a deadline when the wait stops sleeping and spins
PRIORITY = 10  # SCHED_FIFO priority of the writer (the lowest band: above every ordinary process)
# While the writer waits for the interpreter lock, the thread holding it is asked to let go after this
# long (Python's default, 5 ms, would be the writer's lateness whenever the loop is busy).
SWITCH_INTERVAL = 0.0002

_refused: list[str] = []  # why SCHED_FIFO was refused, said once per process


def wait_until(deadline: float, spin: float = SPIN) -> None:
    """Return at time.monotonic() >= deadline: sleep, then spin the last `spin` seconds."""
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return
        if left > spin:
            time.sleep(left - spin)


def realtime_priority(priority: int = PRIORITY) -> str | None:
    """Put the calling thread (only it: Linux schedules threads) under SCHED_FIFO; None when done, else
    why not (no permission, no such policy). Never needs root: a refusal is an answer, not an error."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as exc:
        return str(exc) or type(exc).__name__
    return None


class Delivery:
    """One writer thread. `submit(deadline, write, data)` calls `write(data)` at time.monotonic() ==
    deadline (in deadline order; ties in submission order), or at once when the deadline has passed."""

    def __init__(self, name: str = "delivery", *, spin: float = SPIN, priority: int | None = PRIORITY,
                 keep: int = 100_000) -> None:
        self.name, self.spin, self.priority = name, spin, priority
        self.lateness: deque[float] = deque(maxlen=keep)  # s each write left after its deadline
        self.handed_late = 0  # submitted when its deadline had passed (the loop fell behind its lead)
        self.fifo = False  # the writer runs under SCHED_FIFO
        self._heap: list[tuple[float, int, Callable[[bytes], object], bytes]] = []
        self._seq = itertools.count()
        lock = threading.Lock()
        self._wake = threading.Condition(lock)  # the writer waits on it
        self._done = threading.Condition(lock)  # flush() waits on it
        self._busy = 0  # submitted and not yet written
        self._closing = False
        self._error: BaseException | None = None
        if sys.getswitchinterval() > SWITCH_INTERVAL:
            sys.setswitchinterval(SWITCH_INTERVAL)
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, deadline: float, write: Callable[[bytes], object], data: bytes) -> None:
        self._raise()
        if deadline < time.monotonic():
            self.handed_late += 1
        with self._wake:
            head = self._heap[0][0] if self._heap else None
            heapq.heappush(self._heap, (deadline, next(self._seq), write, data))
            self._busy += 1
            if head is None or deadline < head:  # only a new head changes what the writer waits for
                self._wake.notify()

    def flush(self) -> None:
        """Wait until everything submitted has been written (each at its time)."""
        with self._done:
            while self._busy and self._thread.is_alive():
                self._done.wait(0.1)
        self._raise()

    def close(self) -> None:
        """Write what is pending (at its time) and stop the thread."""
        with self._wake:
            self._closing = True
            self._wake.notify()
        self._thread.join()
        self._raise()

    def _raise(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise RuntimeError(f"{self.name}: a write failed") from error

    def _run(self) -> None:
        if self.priority is not None:
            why = realtime_priority(self.priority)
            self.fifo = why is None
            if why is not None and not _refused:
                _refused.append(why)
                print(f"hil.delivery: SCHED_FIFO refused ({why}); writing at ordinary priority, so device "
                      "timing is only as good as this machine's scheduler", file=sys.stderr)
        while True:
            with self._wake:
                while not self._heap and not self._closing:
                    self._wake.wait()
                if not self._heap:
                    return
                left = self._heap[0][0] - time.monotonic()
                if left > self.spin:
                    self._wake.wait(left - self.spin)  # or until an earlier deadline comes in
                    continue
                deadline, _, write, data = heapq.heappop(self._heap)
            wait_until(deadline, self.spin)
            self.lateness.append(time.monotonic() - deadline)
            try:
                write(data)
            except BaseException as exc:  # handed to the submitting thread
                self._error = exc
            with self._done:
                self._busy -= 1
                if not self._busy:
                    self._done.notify_all()
