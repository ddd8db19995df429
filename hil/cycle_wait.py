"""The lockstep rig's wait for the core: a hub observer that counts the control cycles the core has
answered on the bus, and lets the rig block at a cycle boundary until that cycle is answered, with a
timeout that is counted and reported.

Decision: a cycle is answered once both drives' RPDO1 and a SYNC have been seen since the last answered
cycle, in either order (core/drives.py sends the RPDOs, then the SYNC; the issue's wording has the SYNC
first)."""

from __future__ import annotations

import threading
import time

from core.protocols import canopen as co
from hil.canhub import BusFrame, Fate


class CycleWait:
    def __init__(self, nodes: tuple[int, ...], *, local: set[int] | frozenset[int] = frozenset()) -> None:
        self.needed = {co.RPDO_BASE[0] + n for n in nodes} | {co.SYNC_ID}
        self.local = set(local)  # senders that are not the core (the rig's own nodes)
        self.answered = 0
        self.timeouts: list[int] = []  # cycles the core had not answered in time
        self._seen: set[int] = set()
        self._cond = threading.Condition()

    def record(self, frame: BusFrame) -> None:
        if frame.fate is not Fate.RELAYED or frame.sender in self.local:
            return
        if frame.can_id not in self.needed:
            return
        with self._cond:
            self._seen.add(frame.can_id)
            if self._seen == self.needed:
                self.answered += 1
                self._seen.clear()
                self._cond.notify_all()

    def wait(self, cycles: int, timeout: float) -> bool:
        """Block until `cycles` cycles are answered, at most `timeout` s of wall time (the wait is the
        wall clock's only use here). False, and the cycle counted in `timeouts`, if it was not."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self.answered < cycles:
                left = deadline - time.monotonic()
                if left <= 0:
                    self.timeouts.append(cycles)
                    return False
                self._cond.wait(left)
        return True
