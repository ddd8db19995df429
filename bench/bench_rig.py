"""The rig's speed and timing: every device emulated, its stream started, the walk scenario.

1. Lockstep: the real-time factor (world seconds per wall second; the median of --repeat runs) and
   each part's share of the wall time (physics, depth, laser, emulators, hub, recorder, ...;
   hil.profile, exclusive times) in the median run, at each --depth size.
2. Real time: the MTi's period as a host process sees it (wall time of each MTData message's arrival
   at the pty's other end, first second of measurement skipped): median period, p50/p90/p99/max of
   |period - 10 ms|. For the rig with its delivery (the loop `lead` ahead, hil.delivery.process's
   worker processes sending each emission at its device time), the old way (no lead, the loop sleeps to
   each event and writes when it gets there), the MTi alone under hil.realtime (a worker too); each with
   the host an ordinary process and under SCHED_FIFO (the host's own wake-ups are part of what it sees);
   and the bare 10 ms wake-up loops (bench_wakeup.py).
The machine is shared: quote the figures with its load (printed).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.bench_wakeup import waker
from firmware_emulators.imu_model import AT_REST
from firmware_emulators.kinect_wire import Mode
from firmware_emulators.mti import MtiEmulator
from hil import rigfile
from hil.child_env import checkout_env
from hil.clock import RealtimeClock
from hil.delivery.fair_slice import kernel_default
from hil.devices import start_streams
from hil.devices.kinect import MODE as KINECT_MODE
from hil.ports.pty import PtyPort
from hil.realtime import run_serial_realtime
from hil.rig import Rig, RunReport
from hil.scenarios.walk import SCENARIO

# The host: reads the MTi's pty and stamps every whole Xbus message with the wall time it arrived.
HOST = """
import json, os, select, sys, termios, time, tty
from core.protocols.xbus import XbusDecoder
if sys.argv[3] == "fifo":
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
    except OSError as exc:
        print(f"host: SCHED_FIFO refused ({exc}); reading at ordinary priority", file=sys.stderr)
fd = os.open(sys.argv[1], os.O_RDWR | os.O_NOCTTY)
tty.setraw(fd)
dec, stamps, end = XbusDecoder(), [], time.monotonic() + float(sys.argv[2])
while time.monotonic() < end:
    if select.select([fd], [], [], 0.05)[0]:
        now = time.monotonic()
        stamps += [now] * len(dec.feed(os.read(fd, 4096)))
print(json.dumps(stamps))
"""


def run(realtime: bool, duration: float, mode: Mode = KINECT_MODE, *, delivered: bool = True,
        lead: float | None = None,
        host: str = "") -> tuple[Rig, RunReport, float, list[float], list[float], int, str]:
    """One run of the rig alone (a scripted master, no core): the rig, its report, wall time, the host's
    arrival stamps, the writers' lateness (s), how many emissions reached them after their time and
    each writer's scheduling."""
    spec = rigfile.load(duration=duration, realtime=realtime, core=False)
    if lead is not None:
        spec = dataclasses.replace(spec, lead=lead)
    work = Path(tempfile.mkdtemp(prefix="bench-rig-"))
    rig = Rig(spec, SCENARIO, work, work / "run.mcap")
    try:
        if not delivered:
            assert isinstance(rig.clock, RealtimeClock)
            for d in rig.deliveries:
                d.close()
            rig.deliveries, rig.clock.lead = [], 0.0  # as before the workers: the loop sleeps to each
            for link in rig.links:                     # event and writes when it gets there
                link.send = None
        proc = None
        if host:
            proc = mti_host(rig.ports()["mti"], duration + 2, host)
            time.sleep(1.0)  # the host has opened the pty
        hosts = start_streams(rig.ports(), {"kinect": mode})
        t0 = time.perf_counter()
        report = rig.run()
        wall = time.perf_counter() - t0
        writers = [x for dl in rig.deliveries for x in dl.lateness]
        handed_late = sum(dl.handed_late for dl in rig.deliveries)
        scheduling = ", ".join(f"{d.name} {'SCHED_FIFO' if d.fifo else 'ordinary'}" for d in rig.deliveries)
        hosts.close()
        stamps = json.loads(proc.communicate(timeout=duration + 30)[0]) if proc is not None else []
    finally:
        rig.close()
        shutil.rmtree(work)
    return rig, report, wall, stamps, writers, handed_late, scheduling


def mti_host(path: str, seconds: float, priority: str) -> subprocess.Popen[str]:
    with kernel_default():  # an ordinary host is any process on the machine, not the rig's child
        return subprocess.Popen([sys.executable, "-c", HOST, path, str(seconds), priority], text=True,
                                stdout=subprocess.PIPE, env=checkout_env())


def jitter(stamps: list[float]) -> str:
    t = np.array(stamps)
    period = np.diff(t[t >= t[0] + 1.0]) * 1e3
    err = np.abs(period - 10.0)
    return (f"median {np.median(period):.3f} ms, jitter p50 {np.median(err):.3f} ms, p90 "
            f"{np.percentile(err, 90):.3f} ms, p99 {np.percentile(err, 99):.3f} ms, "
            f"max {err.max():.3f} ms over {len(period)} periods")


def alone(duration: float, host: str) -> list[float]:
    """The MTi alone on a pty, paced by hil.realtime (as `lead-hil emulate mti`)."""
    with PtyPort() as port:
        proc = mti_host(port.slave_path, duration + 1, host)
        stop = threading.Event()
        runner = threading.Thread(target=run_serial_realtime,
                                  args=(MtiEmulator(), port, lambda t: AT_REST, stop), daemon=True)
        runner.start()
        time.sleep(duration)
        stop.set()
        runner.join()
        return list(json.loads(proc.communicate(timeout=30)[0]))


def bare(duration: float, fifo: bool) -> str:
    """A bare loop waking every 10 ms (bench_wakeup.py): ordinary sleep, or FIFO sleep and spin."""
    late: list[float] = []
    t = threading.Thread(target=waker, args=(fifo, fifo, duration, late))
    t.start()
    t.join()
    d = np.array(late) * 1e3
    return (f"lateness p50 {np.median(d):.3f} ms, p90 {np.percentile(d, 90):.3f} ms, "
            f"p99 {np.percentile(d, 99):.3f} ms, max {d.max():.3f} ms")


def lockstep(duration: float, repeat: int, mode: Mode) -> None:
    runs = sorted((run(False, duration, mode) for _ in range(repeat)), key=lambda r: r[2])
    walls = [r[2] for r in runs]
    rig, wall = runs[len(runs) // 2][0], runs[len(runs) // 2][2]
    print(f"lockstep, {duration:.0f} s of world time, depth {mode.width}x{mode.height}: median of {repeat} "
          f"runs {wall:.2f} s wall, real-time factor {duration / wall:.2f} (runs: "
          + ", ".join(f"{duration / w:.2f}" for w in walls) + ")")
    for part, share in rig.profile.shares().items():
        per_s = rig.profile.seconds[part] / duration * 1e3
        print(f"  {part:18s} {share * 100:5.1f} %  ({per_s:6.1f} ms per world second)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=10.0, help="s of world time per run")
    ap.add_argument("--repeat", type=int, default=1, help="lockstep runs per depth size (median shown)")
    ap.add_argument("--depth", default="320x240", help="Kinect mode(s), comma-separated: 320x240,640x480")
    ap.add_argument("--lockstep-only", action="store_true", help="skip the real-time part")
    ap.add_argument("--leads", default="", help="real time: leads (s, comma-separated) to run the rig with "
                                                "besides the rig file's")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    run(False, 1.0)  # warm-up: numba's compiled kernels loaded from the cache
    for size in args.depth.split(","):
        width, height = (int(v) for v in size.split("x"))
        lockstep(args.duration, args.repeat, Mode(width, height, 30))
    if args.lockstep_only:
        return
    d = args.duration
    print(f"real time, {d:.0f} s each (MTi period at the host; target: jitter p99 <= 0.5 ms); "
          f"load average {os.getloadavg()[0]:.2f}")
    leads = [None, *(float(x) for x in args.leads.split(",") if x)]
    for host in ("ordinary", "fifo"):
        for lead in leads:
            rig, report, _, stamps, writers, handed_late, scheduling = run(True, d, lead=lead, host=host)
            w = np.array(writers) * 1e3
            print(f"  rig, delivered (lead {rig.spec.lead * 1e3:.0f} ms), {host} host: {jitter(stamps)}; "
                  f"the loop fell at most {report.max_lateness * 1e3:.2f} ms behind the wall clock (at "
                  f"{report.max_lateness_at:.2f} s); the "
                  f"writers ({scheduling}) lateness p50 "
                  f"{np.median(w):.3f} / p99 {np.percentile(w, 99):.3f} ms, "
                  f"{handed_late} of {len(w)} emissions handed to them after their time")
        _, report, _, stamps, _, _, _ = run(True, d, delivered=False, host=host)
        print(f"  rig, old way (no lead, the loop writes), {host} host: {jitter(stamps)}; "
              f"the loop fell at most {report.max_lateness * 1e3:.2f} ms behind")
        print(f"  MTi alone (hil.realtime, delivered), {host} host: {jitter(alone(d, host))}")
    print(f"  bare 10 ms loop, ordinary sleep:   {bare(d, False)}")
    print(f"  bare 10 ms loop, FIFO sleep+spin:  {bare(d, True)}")
    print(f"load average {os.getloadavg()[0]:.2f} after")


if __name__ == "__main__":
    main()
