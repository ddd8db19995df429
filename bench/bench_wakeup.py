"""The machine's floor for device timing: how late a bare loop that wakes every 10 ms really wakes up.

Ways of waiting, all in this one process, run in turns of 2 s (so the machine's load falls on each
alike): sleep alone or sleep and spin the last 0.3 ms (hil.delivery.timing.wait_until), as an ordinary thread
(SCHED_OTHER) or under SCHED_FIFO; and the FIFO waiter while another thread of the process is busy in
Python (as the rig's loop is), with Python's default 5 ms switch interval and with 0.2 ms (what the
rig's writer thread used before the writes moved to a process of their own, hil.delivery.process).
Prints lateness p50/p90/p99/max per way and each p99 as a ratio of the ordinary sleep's; then the
gaps a FIFO thread that only spins sees in its own clock reads (the CPU taken from the whole machine).
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hil.delivery.timing import realtime_priority, wait_until

PERIOD = 0.01
TURN = 2.0  # s per way per round
SPIN_TURN = 0.5  # s per round of the FIFO spinner (it holds a whole core)
SWITCH_INTERVAL = 0.0002  # s: the holder of the interpreter lock is asked to let go after this long


def waker(fifo: bool, spin: bool, seconds: float, out: list[float]) -> None:
    if fifo and (why := realtime_priority()) is not None:
        raise SystemExit(f"SCHED_FIFO refused: {why}")
    t0 = time.monotonic()
    for k in range(1, round(seconds / PERIOD)):
        deadline = t0 + k * PERIOD
        if spin:
            wait_until(deadline)
        else:
            time.sleep(max(0.0, deadline - time.monotonic()))
        out.append(time.monotonic() - deadline)


def spinner(seconds: float, out: list[float]) -> None:
    """A FIFO thread that never sleeps: the gaps between its clock reads are time the CPU itself was taken
    from this machine (the hypervisor's), which no priority inside it can win back."""
    if (why := realtime_priority()) is not None:
        raise SystemExit(f"SCHED_FIFO refused: {why}")
    t0 = last = time.monotonic()
    while last - t0 < seconds:
        now = time.monotonic()
        if now - last > 1e-4:
            out.append(now - last)
        last = now


def busy_python(stop: threading.Event) -> None:
    """Another thread that holds the interpreter lock as the rig's loop does (pure Python work)."""
    x = 0
    while not stop.is_set():
        for i in range(1000):
            x ^= i


WAYS = {  # name: (fifo, spin, a busy Python thread, switch interval)
    "ordinary, sleep": (False, False, False, None),
    "ordinary, sleep+spin": (False, True, False, None),
    "FIFO, sleep": (True, False, False, None),
    "FIFO, sleep+spin": (True, True, False, None),
    "FIFO, sleep+spin, busy GIL, 5 ms switch": (True, True, True, 0.005),
    f"FIFO, sleep+spin, busy GIL, {SWITCH_INTERVAL * 1e3:.1f} ms switch": (True, True, True, SWITCH_INTERVAL),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=10.0, help="s per way (in turns of 2 s)")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    late: dict[str, list[float]] = {w: [] for w in WAYS}
    for _ in range(max(1, round(args.seconds / TURN))):
        for way, (fifo, spin, busy, switch) in WAYS.items():
            stop = threading.Event()
            hog = threading.Thread(target=busy_python, args=(stop,)) if busy else None
            if switch is not None:
                sys.setswitchinterval(switch)
            if hog is not None:
                hog.start()
            t = threading.Thread(target=waker, args=(fifo, spin, TURN, late[way]))
            t.start()
            t.join()
            stop.set()
            if hog is not None:
                hog.join()
            sys.setswitchinterval(0.005)
    gaps: list[float] = []
    for _ in range(max(1, round(args.seconds / TURN))):
        spinner(SPIN_TURN, gaps)
    print(f"load average {os.getloadavg()[0]:.2f} after")
    base = float(np.percentile(late["ordinary, sleep"], 99))
    for way, values in late.items():
        d = np.array(values) * 1e3
        p99 = float(np.percentile(d, 99))
        print(f"  {way:42s} lateness p50 {np.median(d):7.3f} ms, p90 {np.percentile(d, 90):7.3f} ms, "
              f"p99 {p99:7.3f} ms, max {d.max():7.3f} ms  (p99 {p99 / (base * 1e3):.3f} x ordinary sleep; "
              f"{np.mean(d > 0.5) * 100:.2f} % > 0.5 ms)")
    g = np.array(gaps) * 1e3
    n = max(1, round(args.seconds / TURN))
    print(f"  a FIFO thread spinning {n * SPIN_TURN:.1f} s: {len(g)} gaps > 0.1 ms in its clock reads, "
          f"{int(np.sum(g > 0.5))} > 0.5 ms, longest {g.max() if len(g) else 0:.3f} ms, "
          f"{g[g > 0.5].sum() if len(g) else 0:.1f} ms lost in those > 0.5 ms")


if __name__ == "__main__":
    main()
