"""The rig's one clock. Everything in the harness (world, emulators, the CAN hub's bus time, the recorder)
reads time from it; only the rig advances it.

- `LockstepClock`: time is whatever the rig last set; advancing never waits.
- `RealtimeClock`: the same, but `advance(t)` first waits until the wall clock reaches t - lead: the loop
  runs `lead` ahead, and a delivery worker (hil.delivery.process) puts each emission on its port at
  `wall(t)` of its own device time, so the loop's pace needs no precision and a slow step does not
  delay a write.
"""

from __future__ import annotations

import threading
import time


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

    def __init__(self, lead: float = 0.0) -> None:
        super().__init__()
        self.lead = lead
        self._wall0 = time.monotonic()  # the pacing itself is the wall clock's only use

    def start(self) -> None:
        """Wall time now is the current rig time (a run may start long after the rig was built)."""
        self._wall0 = time.monotonic() - self.now()

    def advance(self, t: float) -> None:
        left = self.wall(t) - self.lead - time.monotonic()
        if left > 0:
            time.sleep(left)
        super().advance(t)

    def wall(self, t: float) -> float:
        """The time.monotonic() at which rig time t is due."""
        return self._wall0 + t

    def lateness(self) -> float:
        """How far behind the wall clock (not the lead) the loop is: then its emissions leave late."""
        return max(0.0, time.monotonic() - self.wall(self.now()))
