"""Where a rig's wall time goes: exclusive time per part (a part's time excludes the parts nested in it,
e.g. the recorder inside an emulator's write). perf_counter is read for the measurement only."""

from __future__ import annotations

import threading
import time
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager


class Profile:
    """Counts the rig's own (main) thread only."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self._stack: list[list[float]] = []  # [start, time spent in nested parts]

    @contextmanager
    def part(self, name: str) -> Iterator[None]:
        if threading.current_thread() is not threading.main_thread():  # the hub's thread: not counted
            yield
            return
        frame = [time.perf_counter(), 0.0]
        self._stack.append(frame)
        try:
            yield
        finally:
            self._stack.pop()
            total = time.perf_counter() - frame[0]
            self.seconds[name] += total - frame[1]
            if self._stack:
                self._stack[-1][1] += total

    def shares(self) -> dict[str, float]:
        whole = sum(self.seconds.values()) or 1.0
        return {k: v / whole for k, v in sorted(self.seconds.items(), key=lambda kv: -kv[1])}
