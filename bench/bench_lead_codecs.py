"""Decode throughput of the lead's sensor codecs, and the CPU share of decoding both streams at their
real rates (target: at most 0.5 % of one core).

The streams are made by the emulators, configured by the real drivers over a pty (10 s of each,
lockstep): the MTi-300 (MTData2) and the first-generation MTi (legacy MTData) at 100 Hz as the driver
sets them up, and the capture board at 250 Hz. Each figure is the median of several runs; the wall
clock is read here only to time them.

    .venv/bin/python bench/bench_lead_codecs.py
"""

from __future__ import annotations

import gc
import os
import statistics
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import serial

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from timing import no_options

from core.description import load
from core.drivers.encoder_board import EncoderBoardDriver
from core.drivers.mti import MtiDriver
from core.drivers.serialport import open_port
from core.protocols import encoder_board as eb
from core.protocols import xbus
from core.protocols import xbus_mtdata as mtdata
from core.protocols import xbus_mtdata2 as mtdata2
from firmware_emulators.encoder_board import EncoderBoard
from firmware_emulators.mti import MtiEmulator
from hil.ports.pty import PtyPort
from hil.realtime import run_serial_realtime

SECONDS = 10.0
REPEATS = 15


def configured_mti(model: str) -> tuple[MtiEmulator, MtiDriver]:
    """The emulator set up by the real driver, over a pty in real time (about a second)."""
    emu = MtiEmulator(model, seed=1)
    stop = threading.Event()
    with PtyPort() as port:
        runner = threading.Thread(target=run_serial_realtime, args=(emu, port, lambda t: emu.truth, stop))
        runner.start()
        drv = MtiDriver(open_port(port.slave_path, 115200))
        try:
            drv.configure()
        finally:
            stop.set()
            runner.join()
            drv.close()
    return emu, drv


def record(device: MtiEmulator | EncoderBoard, t0: float) -> bytes:
    """SECONDS of the device's output from t0, stepped every 0.5 ms."""
    out = bytearray()
    for i in range(1, round(SECONDS / 0.0005) + 1):
        out += b"".join(e.data for e in device.step(t0 + i * 0.0005, b""))
    return bytes(out)


def timed(fn: Callable[[], object]) -> float:
    start = time.perf_counter()  # benchmark timing only
    fn()
    return time.perf_counter() - start


def fresh_mti(like: MtiDriver) -> MtiDriver:
    """A driver in the state `like` was left in by configure(), at the start of its stream."""
    d = MtiDriver(like.port)
    d._layout, d._period, d._step = like._layout, like._period, like._step
    return d


def main() -> None:
    no_options(__doc__)
    joints = load().linkage.joints
    unused_port = serial.serial_for_url("loop://")  # feed() decodes what it is given; the port is idle
    streams = {}
    drivers = {}
    for model in ("mti-300", "mti-1g"):
        emu, drv = configured_mti(model)
        streams[model] = record(emu, emu._line_free)
        drivers[model] = drv
    streams["board"] = record(EncoderBoard(seed=1), 0.0)
    sizes = ", ".join(f"{k} {len(v)} B" for k, v in streams.items())
    print(f"streams ({SECONDS:.0f} s each): {sizes}; load average {os.getloadavg()[0]:.1f} on "
          f"{os.cpu_count()} cores")

    board_bytes = streams["board"]
    # The set-up (emulators, numpy, recorded streams) is a large heap the collector would rescan while
    # the decoders allocate; a long-running robot process freezes its start-up objects the same way.
    gc.freeze()
    layout = drivers["mti-1g"]._layout
    assert layout is not None
    paths: list[tuple[str, str, Callable[[bytes], object]]] = [
        ("xbus framing", "mti-300", lambda d: xbus.XbusDecoder().feed(d)),
        ("xbus + MTData2 items", "mti-300",
         lambda d: [mtdata2.decode_mtdata2(m.data) for m in xbus.XbusDecoder().feed(d)]),
        ("xbus + legacy MTData", "mti-1g",
         lambda d: [mtdata.decode_mtdata(layout, m.data) for m in xbus.XbusDecoder().feed(d)]),
        ("board framing", "board", lambda d: eb.FrameDecoder().feed(d)),
        ("board + SAMPLE", "board",
         lambda d: [eb.decode_sample(f.payload) for f in eb.FrameDecoder().feed(d)]),
        ("MTi driver (MTData2)", "mti-300", lambda d: fresh_mti(drivers["mti-300"]).feed(d)),
        ("MTi driver (legacy)", "mti-1g", lambda d: fresh_mti(drivers["mti-1g"]).feed(d)),
        ("board driver (angles)", "board", lambda d: EncoderBoardDriver(unused_port, joints).feed(d)),
    ]
    # Round-robin over the paths, each round with its own baseline (one C pass over the board's bytes),
    # so that load from other processes lands on every path alike; medians over the rounds.
    runs: dict[str, list[float]] = {name: [] for name, _, _ in paths}
    ratios: dict[str, list[float]] = {name: [] for name, _, _ in paths}
    for _ in range(REPEATS):
        for name, stream, fn in paths:
            data = streams[stream]
            base = timed(lambda: sum(board_bytes)) * len(data) / len(board_bytes)
            runs[name].append(timed(lambda: fn(data)))  # noqa: B023
            ratios[name].append(runs[name][-1] / base)
    share = {}
    print(f"{'path':24} {'MB/s':>7} {'real B/s':>9} {'CPU share':>10} {'x byte-sum':>11}")
    for name, stream, _ in paths:
        s = statistics.median(runs[name])
        data = streams[stream]
        share[name] = s / SECONDS
        print(f"{name:24} {len(data) / s / 1e6:7.2f} {len(data) / SECONDS:9.0f} {share[name] * 100:9.4f}% "
              f"{statistics.median(ratios[name]):11.1f}")
    codecs = share["xbus + MTData2 items"] + share["board + SAMPLE"]
    whole = share["MTi driver (MTData2)"] + share["board driver (angles)"]
    legacy = share["MTi driver (legacy)"] + share["board driver (angles)"]
    print(f"codecs, MTi-300 + board at real rates:        {codecs * 100:.3f} % of one core (target <= 0.5 %)")
    print(f"drivers (to angles), MTi-300 + board:         {whole * 100:.3f} % of one core")
    print(f"drivers (to angles), first-gen MTi + board:   {legacy * 100:.3f} % of one core")


if __name__ == "__main__":
    main()
