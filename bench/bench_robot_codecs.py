"""Decode throughput of the robot's serial-sensor codecs (SCIP 2.0, StarGazer), and what decoding costs
at the sensors' real rates: computed from the throughput, and measured with the drivers reading the
emulators over ptys in real time.

    /work/venv/bin/python bench/bench_robot_codecs.py [--seconds 10]

Wall-clock and CPU clocks are read here, and only here, because measuring them is the point.
"""

from __future__ import annotations

import argparse
import math
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import serial

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core.drivers.hokuyo import HokuyoLaser  # noqa: E402
from core.drivers.serialport import open_port  # noqa: E402
from core.drivers.stargazer import LandmarkMap, StarGazerDriver  # noqa: E402
from core.protocols import scip2, stargazer  # noqa: E402
from firmware_emulators.stargazer import StarGazer, StarGazerTruth  # noqa: E402
from firmware_emulators.utm30lx import Utm30lx  # noqa: E402
from hil.scene2d import paper_arena  # noqa: E402

CHUNK = 4096  # bytes per feed, about what a driver's read returns


def laser_stream(scans: int) -> bytes:
    """What a UTM-30LX sends streaming MD over all 1081 steps (the heaviest case: ~135 kB/s)."""
    dev = Utm30lx(seed=1)
    dev.set_truth(paper_arena().ranges(1.0, 1.5, math.pi / 2, (np.arange(1081) - 540) * (2 * math.pi / 1440)))
    out = b"".join(e.data for e in dev.step(0.0, b"MD0000108001000\n"))
    return out + b"".join(e.data for e in dev.step(scans * 0.025, b""))


def stargazer_stream(results: int) -> bytes:
    dev = StarGazer(list(LandmarkMap.load().landmarks.values()), update_delay=0.0, missed_calc_stops=0)
    dev.set_truth(StarGazerTruth(2.3, 3.1, 0.4, 0.6))
    dev.step(0.0, stargazer.command("CalcStart"))
    return b"".join(e.data for e in dev.step(results * 0.1, b""))


def throughput(make: Callable[[], Callable[[bytes], object]], data: bytes, repeat: int = 7) -> float:
    """Median MB/s of feeding `data` in CHUNK pieces to a fresh decoder."""
    runs = []
    for _ in range(repeat):
        feed = make()
        t0 = time.perf_counter()
        for i in range(0, len(data), CHUNK):
            feed(data[i:i + CHUNK])
        runs.append(len(data) / (time.perf_counter() - t0) / 1e6)
    return statistics.median(runs)


def split_lines(data: bytes) -> object:
    """Baseline: only cutting the bytes into lines, no checks, no numbers."""
    return data.split(b"\n")


class TimedLink:
    """A port whose reads are timed in CPU time, to tell the port's cost from the driver's own."""

    def __init__(self, port: serial.SerialBase) -> None:
        self.port = port
        self.cpu = 0.0

    def read(self, size: int = 1) -> bytes:
        c = time.process_time()
        data: bytes = self.port.read(size)
        self.cpu += time.process_time() - c
        return data

    def write(self, data: bytes, /) -> int | None:
        n: int | None = self.port.write(data)
        return n

    @property
    def in_waiting(self) -> int:
        n: int = self.port.in_waiting
        return n

    def reset_input_buffer(self) -> None:
        self.port.reset_input_buffer()

    def close(self) -> None:
        self.port.close()


def realtime_cpu(seconds: float, devices: tuple[str, ...]) -> tuple[float, float, int, int]:
    """The drivers of `devices` reading their emulators (other processes, ptys) for `seconds`: CPU share
    of this process in all and in port reads, and the scans and fixes it got."""
    links = {name: Path(f"/tmp/bench-{name}-{time.monotonic_ns()}") for name in devices}
    procs = [subprocess.Popen([sys.executable, "-m", "hil.cli", "emulate", name, "--link", str(link),
                               *(["--update-delay", "0.2"] if name == "stargazer" else [])],
                              cwd=ROOT, stdout=subprocess.PIPE, text=True) for name, link in links.items()]
    try:
        for p in procs:
            assert p.stdout is not None and "emulator on" in p.stdout.readline()
        ports = {name: TimedLink(open_port(str(link), 115200, timeout=0.01)) for name, link in links.items()}
        sg = laser = None
        if "stargazer" in ports:  # first: its set-up takes a while, and the laser would stream unread
            sg = StarGazerDriver(ports["stargazer"], LandmarkMap.load(), byte_gap=0.002)
            sg.start()
        if "laser" in ports:
            laser = HokuyoLaser(ports["laser"])
            laser.start()
        scans = fixes = 0
        read0 = sum(p.cpu for p in ports.values())
        c0, w0 = time.process_time(), time.perf_counter()
        while time.perf_counter() - w0 < seconds:
            scans += len(laser.poll()) if laser else 0
            fixes += len(sg.poll()) if sg else 0
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        reads = sum(p.cpu for p in ports.values()) - read0
        if laser:
            laser.stop()
        if sg:
            sg.stop_calc()
        return cpu / wall, reads / wall, scans, fixes
    finally:
        for p in procs:
            p.terminate()
            p.wait(10)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=10.0, help="length of the real-time run")
    args = ap.parse_args()
    lz = laser_stream(400)
    sgz = stargazer_stream(4000)
    laser_rate = len(lz) / (400 * 0.025)
    sg_rate = len(sgz) / (4000 * 0.1)

    base = throughput(lambda: split_lines, lz)
    lz_mbs = throughput(lambda: scip2.ReplyDecoder().feed, lz)
    sg_base = throughput(lambda: split_lines, sgz)
    sg_mbs = throughput(lambda: stargazer.StarGazerDecoder().feed, sgz)
    print(f"SCIP 2.0 (MD, 1081 steps): {lz_mbs:8.2f} MB/s decode   baseline split-lines {base:8.1f} MB/s"
          f"   ratio {base / lz_mbs:6.1f}x")
    print(f"StarGazer poses          : {sg_mbs:8.2f} MB/s decode   baseline split-lines {sg_base:8.1f} MB/s"
          f"   ratio {sg_base / sg_mbs:6.1f}x")
    lz_share = laser_rate / (lz_mbs * 1e6)
    sg_share = sg_rate / (sg_mbs * 1e6)
    print(f"real rates: laser {laser_rate / 1000:.1f} kB/s, StarGazer {sg_rate:.0f} B/s")
    print(f"decoding at real rates (from throughput): laser {100 * lz_share:.3f} %, StarGazer "
          f"{100 * sg_share:.4f} %, both {100 * (lz_share + sg_share):.3f} % of one core (target <= 1.5 %)")
    print(f"measured with the drivers on live emulators (pty reads, decoding, conversion; -90..+90 deg "
          f"window), {args.seconds:.0f} s each:")
    for devices in (("laser",), ("stargazer",), ("laser", "stargazer")):
        total, reads, scans, fixes = realtime_cpu(args.seconds, devices)
        print(f"  {' + '.join(devices):18s}: {100 * total:5.2f} % of one core: pyserial reads "
              f"{100 * reads:.2f} %, decoding and conversion {100 * (total - reads):.2f} %; "
              f"{scans / args.seconds:.1f} scans/s, {fixes / args.seconds:.1f} fixes/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
