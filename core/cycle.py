"""When may control cycle k run? When every active stream is complete up to the cycle's time T_k.

A stream of period P whose newest sample is stamped t will send nothing stamped before t + P(1 - m):
it is complete up to there. The margin m covers device clock jitter. Cycle k takes the samples stamped
before T_k, so it never depends on which of two ports delivered first — the rule that makes lockstep runs
reproducible, and costs the robot no more than the transport's own latency. A stream that has been
declared lost no longer holds cycles back, nor does one that is late: the master (the time base) is
`wait` past T_k and the stream still has not sent what T_k needs (a stream falling silent must not
stop the cycles, and with them every command to the drives, until it is declared lost). The gate reads
each stream's own record (`Stream`, kept by the core app), so there is one record per stream.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class Stream:
    """One input stream: what the gate decides with (period, newest, lost) and what the core reports."""

    period: float
    samples: int = 0
    newest: float = -math.inf  # master time of the newest sample
    since: float = -math.inf  # master time from which its silence counts (the grid's start)
    arrived: float = 0.0  # wall clock (monotonic) of the last report: the master's port timeout
    lost: bool = False  # declared lost: it no longer holds cycles back
    late: bool = False  # a cycle went on without it (reported once, until it sends again)
    errors: int = 0
    last_error: str = ""


class CycleGate:
    def __init__(self, period: float, first: float, *, margin: float = 0.25, master: str | None = None,
                 wait: float = math.inf) -> None:
        """`master`: the stream whose time is the time base; the others hold a cycle back until it is
        `wait` s past the cycle's time."""
        if not period > 0:
            raise ValueError("the cycle period must be positive")
        if not 0.0 <= margin < 1.0:
            raise ValueError("the margin must be in [0, 1)")
        if not wait > 0:
            raise ValueError("the wait for a late stream must be positive")
        self.period = period
        self.margin = margin
        self.master, self.wait = master, wait
        self._k = 0
        self._first = first
        self._streams: dict[str, Stream] = {}

    @property
    def due(self) -> float:
        """T_k of the next cycle (computed from k, so it never accumulates rounding)."""
        return self._first + self._k * self.period

    def add_stream(self, name: str, stream: Stream) -> None:
        """Gate cycles on `stream` (its record, read as it changes)."""
        if not stream.period > 0:
            raise ValueError(f"stream {name}: the period must be positive")
        self._streams[name] = stream

    def complete_until(self, name: str) -> float:
        s = self._streams[name]
        return s.newest + s.period * (1.0 - self.margin)

    def waiting_on(self) -> list[str]:
        """The active streams that still hold the next cycle back."""
        due = self.due
        master = self._streams.get(self.master) if self.master is not None else None
        past = master is not None and master.newest >= due + self.wait  # the others are late: go on
        return [n for n, s in self._streams.items()
                if not s.lost and self.complete_until(n) < due and not (past and n != self.master)]

    def late(self) -> list[str]:
        """The streams the next cycle goes on without (late, not yet lost)."""
        due = self.due
        return [n for n, s in self._streams.items()
                if not s.lost and n != self.master and self.complete_until(n) < due]

    def ready(self) -> bool:
        return not self.waiting_on()

    def advance(self) -> float:
        """Start the due cycle: returns its T_k and moves on to the next one."""
        t = self.due
        self._k += 1
        return t

    def skip_to(self, t: float) -> None:
        """Skip cycles wholly in the past of t (after a stall), keeping the cycle grid."""
        k = math.floor((t - self._first) / self.period)
        self._k = max(self._k, k)
