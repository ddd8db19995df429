"""A process a run depends on, ended: the error that says so, and how a person says how it ended. Apart
from the watch (hil.run_watch), so that the processes it watches can raise it without importing the rig."""

from __future__ import annotations

import signal


class PeerDied(RuntimeError):
    """A process the run depends on has ended under it."""


def how_it_ended(status: int) -> str:
    """A Popen returncode said as a person would: an exit status, or the signal that killed it."""
    if status < 0:
        try:
            return f"killed by {signal.Signals(-status).name}"
        except ValueError:
            return f"killed by signal {-status}"
    return f"exit status {status}"
