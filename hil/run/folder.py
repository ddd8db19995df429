"""A run's temporary folder (its ptys' links, the Kinect's and the telemetry's sockets), named for the
process that owns it: `lead-hil-<kind>-<pid>-XXXX` in the system's temporary directory.

It is removed on every way out that Python sees (the end, an error, SIGINT and SIGTERM: hil.run.interrupts
turns them into an orderly end). A run killed outright (SIGKILL) cannot remove its own, so each new run
first removes those whose owner is gone.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from pathlib import Path

PREFIX = "lead-hil-"
_OWNED = re.compile(rf"{PREFIX}[a-z]+-(\d+)-")


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def clean_stale(root: str | Path | None = None) -> list[Path]:
    """Remove the run folders under `root` (default: the temporary directory) whose owner has ended;
    the ones removed."""
    removed = []
    for folder in Path(root or tempfile.gettempdir()).glob(f"{PREFIX}*"):
        m = _OWNED.match(folder.name)
        if m and folder.is_dir() and not alive(int(m.group(1))):
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
    return removed


def run_folder(kind: str) -> tempfile.TemporaryDirectory[str]:
    """A new folder for a run of `kind` (rig, replay), stale ones removed first; use it with `with`."""
    clean_stale()
    return tempfile.TemporaryDirectory(prefix=f"{PREFIX}{kind}-{os.getpid()}-")
