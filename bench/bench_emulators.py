"""The serial emulators alone, as the rig steps them (at each of their own events, truth set first), for
--duration world seconds with a moving synthetic truth: CPU time per world second of each (median of
--repeat runs) and a digest of every emission (its time and bytes), so that a change that should not
move a device's stream can be checked for it.

The MTi streams by itself; the encoder board too (250 Hz).
"""

from __future__ import annotations

import argparse
import hashlib
import math
import os
import statistics
import struct
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from firmware_emulators.encoder_board import EncoderBoard, EncoderBoardTruth
from firmware_emulators.imu_model import ImuTruth
from firmware_emulators.mti import MtiEmulator


def mti_truth(t: float) -> ImuTruth:
    yaw = 0.3 * math.sin(0.5 * t)
    return ImuTruth((0.2 * math.sin(t), 0.1 * math.cos(t), 9.81), (0.01, -0.02, 0.15 * math.cos(0.5 * t)),
                    (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)))


def encoder_truth(t: float) -> EncoderBoardTruth:
    angles = tuple((0.7 * t + i + 0.2 * math.sin(3 * t + i)) % (2 * math.pi) for i in range(8))
    return EncoderBoardTruth(angles, start=1.0 < t < 1.2)


DEVICES: dict[str, tuple[Callable[[], Any], Callable[[float], Any]]] = {
    "mti": (lambda: MtiEmulator(seed=3), mti_truth),
    "encoders": (lambda: EncoderBoard(seed=4), encoder_truth),
}


def run(name: str, duration: float) -> tuple[float, int, str]:
    """(CPU s per world s, emissions, digest)."""
    make, truth = DEVICES[name]
    dev = make()
    h, n = hashlib.sha256(), 0
    cpu0 = time.process_time()
    while (t := dev.next_event()) is not None and t <= duration:
        dev.set_truth(truth(t))
        for e in dev.step(t, b""):
            h.update(struct.pack("<d", e.t) + e.data)
            n += 1
    cpu = time.process_time() - cpu0
    return cpu / duration, n, h.hexdigest()[:16]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=20.0, help="world s per run")
    ap.add_argument("--repeat", type=int, default=5, help="runs per device (median shown)")
    ap.add_argument("--device", choices=tuple(DEVICES), action="append", help="default: all")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}")
    for name in args.device or DEVICES:
        runs = [run(name, args.duration) for _ in range(args.repeat)]
        assert len({d for *_, d in runs}) == 1, f"{name}: runs differ"
        cpu = [c for c, *_ in runs]
        print(f"{name:9s} {statistics.median(cpu) * 1e3:6.1f} ms CPU per world second (runs: "
              f"{', '.join(f'{c * 1e3:.1f}' for c in cpu)}), {runs[0][1] / args.duration:.0f} emissions per "
              f"world s, digest {runs[0][2]}")
    print(f"load average {os.getloadavg()[0]:.2f} after")


if __name__ == "__main__":
    main()
