"""A device's wrapping counter (a timer, a sequence number) made monotonic, with a plausibility bound:
only a step of at most `max_step` is taken as the counter going on (across a wrap if need be).

A larger step is a jump: one bad value, a gap in the stream (a cable pulled while the device's timer
ran on), or the device restarted its counter. One value cannot tell which, so it is refused (None); if
the next value follows on from it, the counter did jump: a forward step of at most `max_gap` was a gap,
counted as it is (the time that passed), a larger one a restart, and the count goes on `resume` after
the last good value, so it stays monotonic; if the next follows on from the last good value instead,
the refused one was bad. Without the bound, a value one tick below the
last reads as a whole wrap ahead (2^24 ms = 4.7 h for the laser's timer).
"""

from __future__ import annotations


class Unwrap:
    def __init__(self, bits: int, max_step: int, max_gap: int = 0) -> None:
        self.mod = 1 << bits
        self.max_step = max_step
        self.max_gap = max_gap
        self.total = 0
        self.last: int | None = None
        self._base = 0  # added to the first value after forget()
        self._jump: int | None = None  # a refused value, until the next one confirms or refutes it

    def forget(self) -> None:
        """A new stream: the next value starts a new count (from where this one stands, less its
        last raw value, so a counter that kept running keeps its count)."""
        if self.last is not None:
            self._base = self.total - self.last
        self.last = self._jump = None

    def __call__(self, raw: int, resume: int = 1) -> tuple[int, int] | None:
        """(count, step since the last value; 0 for the first), or None for a value that jumped."""
        if self.last is None:
            self.last, self.total = raw, self._base + raw
            return self.total, 0
        step = (raw - self.last) % self.mod
        if step > self.max_step:
            jump = self._jump
            if jump is None or (raw - jump) % self.mod > self.max_step:
                self._jump = raw
                return None
            gap = (jump - self.last) % self.mod
            self.total += gap if gap <= self.max_gap else resume  # where the confirmed jump is counted
            step = (raw - jump) % self.mod
        self.last, self._jump = raw, None
        self.total += step
        return self.total, step
