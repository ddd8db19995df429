"""Whether a process is waiting: every one of its threads asleep (Linux /proc task states), and how
often its threads have gone to sleep so far.

A thread with work to do is running or runnable (R), or in uninterruptible I/O (D); one that waits for
input, a timer or a lock is sleeping (S). Waking a thread makes it runnable at once, so "every thread S"
with nothing left unread in its inputs means the process has done all it can with what it was given.
A wake-up that was over before anyone looked still shows: each return to sleep counts a voluntary
context switch.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Snapshot:
    asleep: bool  # the process exists and all its threads are sleeping
    sleeps: int  # voluntary context switches of all its threads so far
    threads: int


def _tasks(pid: int) -> list[str]:
    try:
        return os.listdir(f"/proc/{pid}/task")
    except FileNotFoundError:
        return []


def snapshot(pid: int) -> Snapshot:
    """The process's threads now (none once it has gone: then it is not asleep)."""
    states, sleeps = [], 0
    for tid in _tasks(pid):
        try:
            status = Path(f"/proc/{pid}/task/{tid}/status").read_text()
        except (FileNotFoundError, ProcessLookupError):
            continue  # the thread ended meanwhile
        for line in status.splitlines():
            if line.startswith("State:"):
                states.append(line.split()[1])
            elif line.startswith("voluntary_ctxt_switches:"):
                sleeps += int(line.split()[1])
    return Snapshot(bool(states) and all(st == "S" for st in states), sleeps, len(states))
