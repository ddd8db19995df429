"""The lead-the-user scenario (walk) in lockstep with every device on the wire and the production core as
its own process (`lead-hil run walk`), at each --depth size (the rig file's devices.kinect.resolution).

Printed per size: the start-up's wall time (devices powering on, the core configuring them: not
counted), the real-time factor of the scenario part (world s / wall s from the core's first cycle; the
median of --repeat runs), each part's share of that wall time in the median run (hil.profile, exclusive
times of the rig's thread, wall and CPU: wall above CPU is the part waiting, for I/O or for a CPU;
"core wait" is the rig blocked at a cycle boundary for the core's answer, "rest of the loop" is what no
part covers), the recorder's overhead (the loop's share: handing records to the recorder's process),
the CPU time of the rig's, the core's and the recorder's processes over the scenario (on a 2-core
machine they compete with each other and with the machine's load, printed), the CPU per world second
of the world (its parts of the profile: physics, laser rays, depth, truth) against the harness on top of
it in the same run (everything else: the rig's process, the core, the recorder), the core's busiest
threads, and the core's own figures from its `stopped` event.
Targets (issue 13; issue 7 had 10x): >= 8x real time at 320x240, >= 5x at 640x480, the harness <= half
the world (everything together <= 0.25 s of CPU per world second at 320x240); recorder <= 10 %.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hil import rigfile
from hil.core_config import core_env, write_core_config
from hil.coreside.process import CoreProcess
from hil.openni2_folder import openni2_folder
from hil.rig import Rig
from hil.scenarios.walk import SCENARIO

TARGET = {"320x240": 8.0, "640x480": 5.0}
WORLD_PARTS = ("physics", "laser", "depth", "truth")  # the profile's parts that are the world's own work
TICK = os.sysconf("SC_CLK_TCK")


@dataclass
class Result:
    size: str
    duration: float  # s of world time in the scenario part
    startup_wall: float  # s: rig.run up to the core's first cycle (power-on and hil.coreside.startup)
    startup_core: float  # s: hil.coreside.startup's own report (the core's first byte to `cycling`)
    wall: float  # s of the scenario part
    seconds: dict[str, float]  # profile parts over the scenario part
    cpu_seconds: dict[str, float]  # the same parts' CPU time of the rig's thread
    rig_cpu: float  # s of CPU of the rig's process (every thread) over the scenario part
    loop_cpu: float  # s of CPU of the rig's own thread (the loop) over the scenario part
    core_cpu: float  # s of CPU of the core's process over the scenario part
    recorder_cpu: float  # s of CPU of the recorder's process (hil.recording.process) over the scenario part
    core_threads: list[float]  # s of CPU of each of the core's threads over the scenario (creation order)
    cycles: int
    timeouts: int
    stopped: dict[str, Any] | None  # the core's `stopped` event
    core_exit: int | None


def process_cpu(pid: int) -> float:
    """utime + stime of a process, every thread (s)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def thread_cpu(pid: int) -> dict[int, float]:
    """utime + stime of each thread of a process (s), by thread id."""
    out = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            fields = Path(f"/proc/{pid}/task/{tid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:  # ended meanwhile
            continue
        out[int(tid)] = (int(fields[11]) + int(fields[12])) / TICK
    return out


def rig_file(work: Path, size: str) -> Path:
    text = rigfile.DEFAULT_PATH.read_text()
    assert 'resolution = "320x240"' in text, "the default rig file names its Kinect resolution"
    path = work / "rig.toml"
    path.write_text(text.replace('resolution = "320x240"', f'resolution = "{size}"'))
    return path


def run(size: str, duration: float) -> Result:
    work = Path(tempfile.mkdtemp(prefix="bench-lead-"))
    try:
        spec = rigfile.load(rig_file(work, size), duration=duration, realtime=False, core=True)
        rig = Rig(spec, SCENARIO, work, work / "run.mcap")
        sink = rig.telemetry
        assert sink is not None
        try:
            core_toml = write_core_config(rig, work / "core.toml")
            rig.attach_core(lambda: CoreProcess(core_toml, work / "core.log", core_env(rig)))
            t0 = time.perf_counter()
            rig.run(0.0)  # power-on and start-up; the scenario's clock starts at the core's first cycle
            startup_wall = time.perf_counter() - t0
            assert rig.core is not None and rig.startup is not None
            rig.profile.seconds.clear()  # the profile of the scenario part alone
            rig.profile.cpu = True
            pid, rec_pid = rig.core.proc.pid, rig.recorder.pid
            cpu0, loop0 = time.process_time(), time.thread_time()
            core0, rec0, threads0 = process_cpu(pid), process_cpu(rec_pid), thread_cpu(pid)
            t1 = time.perf_counter()
            report = rig.run(duration)
            wall = time.perf_counter() - t1
            rig_cpu, loop_cpu = time.process_time() - cpu0, time.thread_time() - loop0
            core_cpu, rec_cpu = process_cpu(pid) - core0, process_cpu(rec_pid) - rec0
            threads1 = thread_cpu(pid)
            core_threads = [threads1[tid] - threads0.get(tid, 0.0) for tid in sorted(threads1)]
            seconds, cpu_seconds = dict(rig.profile.seconds), dict(rig.profile.cpu_seconds)
        finally:
            rig.close()  # stops the core: its `stopped` event arrives
        return Result(size, report.duration - rig.origin, startup_wall, rig.startup.report.wall, wall,
                      seconds, cpu_seconds, rig_cpu, loop_cpu, core_cpu, rec_cpu, core_threads,
                      report.cycles_waited,
                      len(report.core_timeouts), sink.event("stopped"), rig.core_exit)
    finally:
        shutil.rmtree(work)


def show(runs: list[Result]) -> None:
    runs = sorted(runs, key=lambda r: r.duration / r.wall)
    r = runs[len(runs) // 2]
    rtf = [x.duration / x.wall for x in runs]
    target = TARGET.get(r.size)
    met = target is not None and r.duration / r.wall >= target
    verdict = "" if target is None else f" (target >= {target:.0f}: {'met' if met else 'NOT met'})"
    print(f"depth {r.size}, {r.duration:.1f} s of world time with the core: median of {len(runs)} runs "
          f"{r.wall:.2f} s wall, real-time factor {r.duration / r.wall:.2f}{verdict} (runs: "
          + ", ".join(f"{v:.2f}" for v in rtf) + ")")
    print(f"  start-up (not counted): {statistics.median(x.startup_wall for x in runs):.1f} s wall from "
          f"power-on, of which the core's start-up {statistics.median(x.startup_core for x in runs):.1f} s")
    shares = {**r.seconds, "rest of the loop": max(0.0, r.wall - sum(r.seconds.values()))}
    print("  part               share of the wall   wall / CPU ms per world second")
    rest = r.loop_cpu - sum(r.cpu_seconds.values())  # the loop's CPU outside every part
    for part, s in sorted(shares.items(), key=lambda kv: -kv[1]):
        cpu = r.cpu_seconds.get(part, rest if part == "rest of the loop" else None)
        cpu_text = "" if cpu is None else f" / {cpu / r.duration * 1e3:6.1f}"
        print(f"  {part:18s} {s / r.wall * 100:5.1f} %  {s / r.duration * 1e3:20.1f}{cpu_text}")
    print(f"  sum of shares {sum(shares.values()) / r.wall * 100:.1f} %")
    rec = r.seconds.get("recorder", 0.0) / r.wall
    print(f"  recorder overhead {rec * 100:.1f} % of the wall time (target <= 10 %: "
          f"{'met' if rec <= 0.10 else 'NOT met'}): the loop's calls; its process encodes and compresses "
          f"on another CPU ({r.recorder_cpu / r.duration * 1e3:.0f} ms of CPU per world second)")
    wait = r.seconds.get("core wait", 0.0)
    print(f"  without the core wait the rig alone would run at {r.duration / (r.wall - wait):.2f}x")
    cores, load = os.cpu_count() or 1, os.getloadavg()[0]
    both = (r.rig_cpu + r.core_cpu + r.recorder_cpu) / r.wall
    print(f"  CPU over the scenario: rig process {r.rig_cpu:.1f} s ({r.rig_cpu / r.wall:.2f} cores), core "
          f"process {r.core_cpu:.1f} s ({r.core_cpu / r.wall:.2f} cores), recorder process "
          f"{r.recorder_cpu:.1f} s ({r.recorder_cpu / r.wall:.2f} cores); together {both:.2f} of {cores} "
          f"cores, machine load average {load:.2f}")
    busy = r.wall - wait  # the loop's wall time not blocked on the core
    print(f"  the rig's loop had a CPU for {r.loop_cpu / busy * 100:.0f} % of its busy wall time "
          f"({r.loop_cpu:.1f} s CPU of {busy:.1f} s); with a CPU of its own throughout (the loop's CPU + "
          f"the core wait) the factor would be about {r.duration / (r.loop_cpu + wait):.2f}")
    # the load average counts the rig's and the core's runnable threads too: above the core count,
    # something waited for a CPU
    if both > cores / 2 or load > cores:
        print(f"  the core's process competes with the rig's for the {cores} cores"
              + (f" and the machine is oversubscribed (load {load:.2f} > {cores})" if load > cores else "")
              + ": the core wait includes the core waiting for a CPU, and the rig's parts the rig waiting")
    # the world against the harness on top of it, both from this run (issue 13: harness <= half the world)
    world = sum(r.cpu_seconds.get(p, 0.0) for p in WORLD_PARTS)
    harness = r.rig_cpu - world + r.core_cpu + r.recorder_cpu
    per = 1e3 / r.duration
    print(f"  CPU per world second: everything {(world + harness) * per:.0f} ms = the world "
          f"({'/'.join(WORLD_PARTS)}) {world * per:.0f} + the harness {harness * per:.0f} (the rig's process "
          f"outside the world {(r.rig_cpu - world) * per:.0f}, the core {r.core_cpu * per:.0f}, the recorder "
          f"{r.recorder_cpu * per:.0f}); "
          f"harness / world {harness / world if world else math.inf:.2f} (target <= 0.5)")
    busiest = sorted(enumerate(r.core_threads), key=lambda kv: -kv[1])[:6]
    print("  the core's threads (number in creation order: CPU ms per world second): "
          + ", ".join(f"#{i} {s * per:.0f}" for i, s in busiest) + f" of {len(r.core_threads)} threads")
    st = r.stopped or {}
    share = st.get("process_cpu_share")
    print(f"  core (its `stopped` event): {st.get('cycles')} cycles at {st.get('rate_hz') or 0:.1f} Hz of "
          f"wall, main-thread CPU per cycle median {st.get('cpu_ms_median') or 0:.2f} ms / p99 "
          f"{st.get('cpu_ms_p99') or 0:.2f} ms, process CPU {share or 0:.2f} cores while cycling; "
          f"rig waited {r.cycles} cycles, {r.timeouts} unanswered in time; core exit status {r.core_exit}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=60.0, help="s of world time of the scenario part")
    ap.add_argument("--repeat", type=int, default=1, help="runs per depth size (median shown)")
    ap.add_argument("--depth", default="320x240,640x480", help="Kinect modes, comma-separated")
    args = ap.parse_args()
    openni2_folder()  # the emulated Kinect's OpenNI2 plugin, built if missing
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores, "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}", flush=True)
    for size in args.depth.split(","):
        show([run(size, args.duration) for _ in range(args.repeat)])
        sys.stdout.flush()
    print(f"load average {os.getloadavg()[0]:.2f} after")


if __name__ == "__main__":
    main()
