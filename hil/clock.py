"""The rig's one clock. Everything in the harness (world, emulators, the CAN hub's bus time, the recorder)
reads time from it; only the rig advances it.

- `LockstepClock`: time is whatever the rig last set; advancing never waits.
- `RealtimeClock`: the same, but `advance(t)` first waits until the wall clock reaches t (sleeping, then
  spinning the last fraction of a millisecond: a sleep alone overshoots by up to a scheduler tick).
"""

from __future__ import annotations

import threading
import time

SPIN = 0.0003  # s before a deadline when the wait stops sleeping and spins


class LockstepClock:
    realtime = False

    def __init__(self) -> None:
        self._t = 0.0
        self._lock = threading.Lock()  # the hub's thread reads the time while the rig advances it

    def now(self) -> float:
        with self._lock:
            return self._t

    def advance(self, t: float) -> None:
        """Set the time to t (never backwards)."""
        with self._lock:
            if t > self._t:
                self._t = t

    def start(self) -> None:
        """The run begins at the current time."""

    def lateness(self) -> float:
        """How far behind its schedule the loop is (s of wall time); always 0 in lockstep."""
        return 0.0


class RealtimeClock(LockstepClock):
    realtime = True

    def __init__(self) -> None:
        super().__init__()
        self._wall0 = time.monotonic()  # the pacing itself is the wall clock's only use

    def start(self) -> None:
        """Wall time now is the current rig time (a run may start long after the rig was built)."""
        self._wall0 = time.monotonic() - self.now()

    def advance(self, t: float) -> None:
        deadline = self._wall0 + t
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            if left > SPIN:
                time.sleep(left - SPIN)
        super().advance(t)

    def lateness(self) -> float:
        return max(0.0, time.monotonic() - self._wall0 - self.now())
