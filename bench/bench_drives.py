"""The CAN side of the rig alone: the stepped hub with both emulated CiA 402 drives and the scripted master
(hil.devices.drives' DriveBus without a world), stepped at the physics rate (1/240 s) for --duration
world seconds. Each drive's wheel speed is its own motor's (no world), its load a fixed fraction of the
rated torque.

Printed: CPU time of this process per world second (median of --repeat runs), frames on the bus per
world second, and a digest of every frame (id, data, start, end) and both drives' torques, so that a
change that should not move the streams can be checked for it. `--tpdo sync` configures the drives'
TPDOs as the core does (sent at each SYNC); `event` keeps the EDS default (on change, inhibit 0.5 ms),
which the scripted master leaves them at.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import statistics
import struct
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from firmware_emulators.cia402 import Cia402Drive, MotorParams
from hil.canbus.hub import BusFrame, CanHub
from hil.canbus.scripted_master import ScriptedMaster
from hil.devices.drives import NODES, DriveNode

DT = 1.0 / 240.0
PERIOD = 0.02


class Digest:
    """A hub recorder: every frame's id, data and bus times into one hash."""

    def __init__(self) -> None:
        self.h = hashlib.sha256()
        self.frames = 0

    def record(self, f: BusFrame) -> None:
        self.h.update(struct.pack("<I?dd", f.can_id, f.error, f.start, f.end) + f.data)
        self.frames += 1


def run(duration: float, tpdo: str) -> tuple[float, int, str]:
    """(CPU s per world s, frames, digest) of one run."""
    now = [0.0]
    hub = CanHub(0, clock=lambda: now[0], stepped=True)
    digest = Digest()
    hub.add_recorder(digest)
    params = MotorParams()
    drives = [DriveNode(Cia402Drive(n, params), hub.attach()) for n in NODES]
    if tpdo == "sync":
        for dn in drives:
            for comm in (0x1800, 0x1801):
                dn.drive.store[(comm, 2)] = 1
    master = ScriptedMaster(hub.attach(), lambda t: (0.8, 0.3), period=PERIOD, nodes=NODES,
                            wheel_radius=0.165, track_width=0.5, gear_ratio=params.gear_ratio,
                            counts=params.encoder_counts)
    try:
        steps = round(duration / DT)
        cpu0 = time.process_time()
        for k in range(1, steps + 1):
            t = now[0] = k * DT
            master.step(t)
            hub.run_bus()
            for i, dn in enumerate(drives):
                motor = dn.drive.motor
                dn.step(t, motor.omega / params.gear_ratio, (0.3 if i == 0 else -0.3) * params.rated_torque)
                digest.h.update(struct.pack("<d", dn.wheel_torque()))
            hub.run_bus()
        cpu = time.process_time() - cpu0
    finally:
        hub.stop()
    return cpu / duration, digest.frames, digest.h.hexdigest()[:16]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=10.0, help="world s per run")
    ap.add_argument("--repeat", type=int, default=5, help="runs (median shown)")
    ap.add_argument("--tpdo", choices=("sync", "event"), default="sync")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}")
    runs = [run(args.duration, args.tpdo) for _ in range(args.repeat)]
    digests = {d for _, _, d in runs}
    assert len(digests) == 1, f"runs differ: {digests}"
    cpu = [c for c, _, _ in runs]
    print(f"hub + 2 drives + scripted master, TPDOs {args.tpdo}: {statistics.median(cpu) * 1e3:.1f} ms CPU "
          f"per world second (runs: {', '.join(f'{c * 1e3:.1f}' for c in cpu)}), "
          f"{runs[0][1] / args.duration:.0f} frames per world s, digest {runs[0][2]}")
    print(f"load average {os.getloadavg()[0]:.2f} after")


if __name__ == "__main__":
    main()
