"""The lockstep rig's wait for the core: counts the control cycles the core has answered on the bus, and
lets the rig block at a cycle boundary until that cycle is answered, with a timeout that is counted and
reported.

It observes frames as the hub receives them from its socket clients (`CanHub.arrival_observers`); the
hub holds them (hold mode) until the rig releases a cycle's frames (those up to `end(k)`) at that
cycle's boundary, so their bus time is the boundary's whenever they arrived. Decision: a cycle is
answered once both drives' RPDO1 and a SYNC have been seen since the last answered cycle, in either
order (core/drives.py sends the RPDOs, then the SYNC; the issue's wording has the SYNC first)."""

from __future__ import annotations

import threading
import time

from core.protocols import canopen as co


class CycleWait:
    def __init__(self, nodes: tuple[int, ...]) -> None:
        self.needed = {co.RPDO_BASE[0] + n for n in nodes} | {co.SYNC_ID}
        self.answered = 0
        self.ends: list[int] = []  # per answered cycle: the arrival number after its last frame
        self.timeouts: list[int] = []  # cycles the core had not answered in time
        self._seen: set[int] = set()
        self._cond = threading.Condition()

    def arrived(self, number: int, sender: int, can_id: int, data: bytes) -> None:
        if can_id not in self.needed:
            return
        with self._cond:
            self._seen.add(can_id)
            if self._seen == self.needed:
                self.answered += 1
                self.ends.append(number + 1)
                self._seen.clear()
                self._cond.notify_all()

    def end(self, cycle: int) -> int | None:
        """The arrival number after cycle `cycle`'s last frame (1-based), if it has been answered."""
        with self._cond:
            return self.ends[cycle - 1] if cycle <= len(self.ends) else None

    def restart(self) -> None:
        """Count from here on (the lockstep start-up's SYNCs and RPDOs answer no cycle)."""
        with self._cond:
            self.answered = 0
            self.ends.clear()
            self._seen.clear()

    def wait(self, cycles: int, timeout: float, *, count: bool = True) -> bool:
        """Block until `cycles` cycles are answered, at most `timeout` s of wall time (the wait is the
        wall clock's only use here). False, and (`count`) the cycle counted in `timeouts`, if it was not."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self.answered < cycles:
                left = deadline - time.monotonic()
                if left <= 0:
                    if count:
                        self.timeouts.append(cycles)
                    return False
                self._cond.wait(left)
        return True
