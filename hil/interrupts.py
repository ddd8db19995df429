"""SIGINT and SIGTERM during a run: an orderly end, so that the recording is finished, the core is
stopped and the run's folder is removed, and the run's exit status says which signal ended it.

Until a rig's loop has begun (building it, warming up, the core's start-up) a signal raises
`Interrupted`, which unwinds what was built; from then on it sets the rig's `stopping`, and the loop ends
at its next event. A second signal while stopping raises at once.
"""

from __future__ import annotations

import signal
from types import FrameType, TracebackType
from typing import Any

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(BaseException):  # like KeyboardInterrupt: not caught by `except Exception`
    def __init__(self, signum: int) -> None:
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum


class Interrupts:
    def __init__(self) -> None:
        self.signum: int | None = None  # the first signal that came
        self.rig: Any = None
        self._old: dict[int, Any] = {}

    def arm(self, rig: Any) -> None:
        """From now on a signal asks `rig` to stop (once its loop has begun)."""
        self.rig = rig

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        first = self.signum is None
        if first:
            self.signum = signum
        rig = self.rig
        if rig is None or not first or not getattr(rig, "_begun", False):
            raise Interrupted(signum)
        rig.stopping = True

    def __enter__(self) -> Interrupts:
        for sig in SIGNALS:
            self._old[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
