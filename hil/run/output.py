"""A run's output file: named for the run, never silently renamed or overwritten, and not left behind
empty by a run that failed before it recorded anything."""

from __future__ import annotations

from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader

# what the rig records of itself before (or without) any device: not a recording of a run
BOOKKEEPING = ("/faults/schedule", "/rig/")


class OutputExists(Exception):
    """The output is there already (from an earlier run)."""


def claim(path: Path, force: bool) -> Path:
    """`path`, if it may be written: it does not exist, or `force` says to overwrite it."""
    if path.exists() and not force:
        raise OutputExists(f"{path} exists: give --force to overwrite it, or another --out")
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def recorded_nothing(path: Path) -> bool:
    """True if `path` is a finished recording with no message but the rig's bookkeeping. A file cut
    short, or not a recording, is not called empty: it may hold what a recovery can save."""
    try:
        with path.open("rb") as f:
            summary = make_reader(f).get_summary()
    except (OSError, McapError, ValueError, EOFError):
        return False
    if summary is None or summary.statistics is None:
        return False
    topics = {cid: ch.topic for cid, ch in summary.channels.items()}
    return all(topics.get(cid, "").startswith(BOOKKEEPING) or n == 0
               for cid, n in summary.statistics.channel_message_counts.items())


def drop_if_empty(path: Path) -> bool:
    """Remove `path` if it recorded nothing (recorded_nothing); True if it did."""
    if path.exists() and recorded_nothing(path):
        path.unlink()
        return True
    return False
