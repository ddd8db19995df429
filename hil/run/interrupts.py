"""SIGINT and SIGTERM during a run: an orderly end, so that the recording is finished, the core is
stopped and the run's folder is removed, and the run's exit status says which signal ended it.

Before a rig is armed (while it is built) a signal raises `Interrupted`, which unwinds what was built.
Once armed, a signal sets the rig's `stopping`: its loop ends at its next event. Not every stage looks
at `stopping` (the numba warm-up, the lockstep start-up of the core), so if the loop has not ended
(`settle`) within a grace, `Interrupted` is raised where the rig stands, and unwinds it the same way.
A second signal raises at once. Once settled (the rig is closing), a signal is only noted.
"""

from __future__ import annotations

import signal
from types import FrameType, TracebackType
from typing import Any

SIGNALS = (signal.SIGINT, signal.SIGTERM)
GRACE = 1.0  # s beyond the rig's core timeout (the longest wait its loop makes between two looks)


class Interrupted(BaseException):  # like KeyboardInterrupt: not caught by `except Exception`
    def __init__(self, signum: int) -> None:
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum


class Interrupts:
    def __init__(self) -> None:
        self.signum: int | None = None  # the first signal that came
        self.rig: Any = None
        self._settled = False
        self._old: dict[int, Any] = {}

    def arm(self, rig: Any) -> None:
        """From now on a signal asks `rig` to stop (its `stopping`, its `spec.core_timeout`)."""
        self.rig = rig

    def settle(self) -> None:
        """The rig's loop has ended: a signal no longer needs to end it."""
        self._settled = True
        signal.setitimer(signal.ITIMER_REAL, 0.0)

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        first = self.signum is None
        if first:
            self.signum = signum
        if self._settled and first:
            return
        if self.rig is None or not first:
            raise Interrupted(signum)
        self.rig.stopping = True
        signal.setitimer(signal.ITIMER_REAL, self.rig.spec.core_timeout + GRACE)

    def _overdue(self, signum: int, frame: FrameType | None) -> None:
        if not self._settled and self.signum is not None:
            raise Interrupted(self.signum)

    def __enter__(self) -> Interrupts:
        for sig in SIGNALS:
            self._old[sig] = signal.signal(sig, self._handle)
        self._old[signal.SIGALRM] = signal.signal(signal.SIGALRM, self._overdue)
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        for sig, old in self._old.items():
            signal.signal(sig, old)
