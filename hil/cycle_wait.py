"""The lockstep rig's wait for the core: a hub observer that counts the control cycles the core has
answered on the bus (both drives' RPDO1, then one SYNC: core/drives.py's cycle), and lets the rig block
at a cycle boundary until that cycle is answered, with a timeout that is counted and reported."""

from __future__ import annotations

import threading
import time

from core.protocols import canopen as co
from hil.canhub import BusFrame, Fate


class CycleWait:
    def __init__(self, nodes: tuple[int, ...], *, local: set[int] | frozenset[int] = frozenset()) -> None:
        self.rpdos = {co.RPDO_BASE[0] + n for n in nodes}
        self.local = set(local)  # senders that are not the core (the rig's own nodes)
        self.answered = 0
        self.timeouts: list[int] = []  # cycles the core had not answered in time
        self._seen: set[int] = set()
        self._cond = threading.Condition()

    def record(self, frame: BusFrame) -> None:
        if frame.fate is not Fate.RELAYED or frame.sender in self.local:
            return
        with self._cond:
            if frame.can_id in self.rpdos:
                self._seen.add(frame.can_id)
            elif frame.can_id == co.SYNC_ID:
                if self._seen == self.rpdos:
                    self.answered += 1
                    self._cond.notify_all()
                self._seen.clear()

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
