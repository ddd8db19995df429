"""The core's production process on every emulated device (prints figures; not a test).

Starts the bench runners of tests/core_rig.py (every emulator, the CAN hub, the drives, each its own
process), then `python -m core`, lets it run DURATION seconds and prints: cycles and their wall-clock
rate, main-thread CPU per cycle, the whole process's CPU share, CPU per thread (from /proc, over 5 s),
each stream's samples and counters, the hold reasons. Wall-clock reads here are measurements.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from core_rig import Monitor, bench, core, toml  # noqa: E402


def thread_ticks(pid: int) -> dict[str, int]:
    out = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{tid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        out[tid] = int(fields[11]) + int(fields[12])  # utime + stime
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--duration", type=float, default=20.0)
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp, bench(Path(tmp)) as b:
        path = Path(tmp) / "core.toml"
        path.write_text(toml(b.config))
        mon = Monitor(b.config["telemetry"]["socket"])
        started = time.monotonic()
        proc = core(path, b.kinect_socket)
        try:
            mon.until(lambda m: m["topic"] == "/core/cycle", 90)
            print(f"first cycle {time.monotonic() - started:.2f} s after the core was started")
            time.sleep(max(0.0, args.duration - 5.0))
            a = thread_ticks(proc.pid)
            time.sleep(5.0)
            z = thread_ticks(proc.pid)
            hz = os.sysconf("SC_CLK_TCK")
            shares = sorted(((z[t] - a[t]) / 5.0 / hz * 100, t) for t in z if t in a)[::-1]
            print("CPU per thread over 5 s (% of a core; threads in creation order: main, CAN, readers...):")
            print("  " + ", ".join(f"{tid}: {share:.1f}" for share, tid in shares if share > 0.05))
            print(f"  total {sum(s for s, _ in shares):.1f}")
        finally:
            proc.send_signal(signal.SIGTERM)
            proc.communicate(timeout=30)
            time.sleep(0.3)
            mon.close()
        cycles = [m for m in mon.messages if m["topic"] == "/core/cycle"]
        last = cycles[-1]
        for name, s in last["streams"].items():
            print(f"{name}: {s['samples']} samples, {s['errors']} errors, "
                  f"counters {json.dumps(s['counters'])}")
        print("fusion:", last["ekf"]["health"], "linkage samples not fused:", last["linkage_incomplete"])
        print("holds:", dict(collections.Counter(c["controller"]["hold"] for c in cycles)))
        stopped = next(m for m in mon.messages if m.get("event") == "stopped")
        print(f"cycles {stopped['cycles']}, {stopped['rate_hz']:.1f} cycles/s wall over the run; "
              f"main-thread CPU per cycle median {stopped['cpu_ms_median']:.2f} ms, "
              f"p99 {stopped['cpu_ms_p99']:.2f} ms; whole process {100 * stopped['process_cpu_share']:.1f} % "
              f"of a core; load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
