"""Timing shared by the delivery worker (hil.delivery.worker) and the benches: how far ahead of the wall
clock a loop runs, how a writer waits for a deadline, and how it gets SCHED_FIFO.

A writer sleeps until just before a deadline, then spins the last fraction (a sleep alone wakes up late
by the scheduler's slack), under SCHED_FIFO when the process may use it: on a loaded machine an ordinary
thread waits for a core for tens of ms in 1 % of its wake-ups (bench/bench_wakeup.py).
"""

from __future__ import annotations

import os
import time

LEAD = 0.02  # s a loop that hands emissions to a delivery worker runs ahead of the wall clock (default)
SPIN = 0.0003  # s before a deadline when the wait stops sleeping and spins
PRIORITY = 10  # SCHED_FIFO priority of the writer (the lowest band: above every ordinary process)


def wait_until(deadline: float, spin: float = SPIN) -> None:
    """Return at time.monotonic() >= deadline: sleep, then spin the last `spin` seconds."""
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return
        if left > spin:
            time.sleep(left - spin)


def realtime_priority(priority: int = PRIORITY) -> str | None:
    """Put the calling thread (only it: Linux schedules threads) under SCHED_FIFO; None when done, else
    why not (no permission, no such policy). Never needs root: a refusal is an answer, not an error."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as exc:
        return str(exc) or type(exc).__name__
    return None
