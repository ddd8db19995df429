"""Where a rig's wall time goes: exclusive time per part (a part's time excludes the parts nested in it,
e.g. the recorder inside an emulator's write). perf_counter is read for the measurement only; with
`cpu` set, the thread's CPU time too (a syscall per read, so for benches: wall time minus CPU time is
what the part spent waiting, for I/O or for a CPU the core's process had taken).

`part(name)` is entered tens of thousands of times per world second, so it is a plain object with
`__enter__`/`__exit__` (a generator-based context manager cost 5 % of the rig's wall time).
"""

from __future__ import annotations

import threading
import time
from collections import defaultdict
from types import TracebackType


class _Part:
    __slots__ = ("name", "profile")

    def __init__(self, profile: Profile, name: str) -> None:
        self.profile, self.name = profile, name

    def __enter__(self) -> None:
        prof = self.profile
        if threading.get_ident() == prof.main:
            prof._stack.append([time.perf_counter(), 0.0, time.thread_time() if prof.cpu else -1.0, 0.0])

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        prof = self.profile
        if threading.get_ident() != prof.main:  # the hub's thread: not counted
            return
        start, nested, cpu_start, cpu_nested = prof._stack.pop()
        total = time.perf_counter() - start
        prof.seconds[self.name] += total - nested
        cpu = time.thread_time() - cpu_start if cpu_start >= 0.0 else 0.0  # -1: entered with cpu off
        prof.cpu_seconds[self.name] += cpu - cpu_nested
        if prof._stack:
            prof._stack[-1][1] += total
            prof._stack[-1][3] += cpu


class Profile:
    """Counts the thread that made it only (the rig's)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self.cpu_seconds: dict[str, float] = defaultdict(float)  # with `cpu` set
        self.cpu = False
        self.main = threading.get_ident()
        self._stack: list[list[float]] = []  # [start, time in nested parts, the same two in CPU time]
        self._parts: dict[str, _Part] = {}

    def part(self, name: str) -> _Part:
        p = self._parts.get(name)
        if p is None:
            p = self._parts[name] = _Part(self, name)
        return p

    def shares(self) -> dict[str, float]:
        whole = sum(self.seconds.values()) or 1.0
        return {k: v / whole for k, v in sorted(self.seconds.items(), key=lambda kv: -kv[1])}
