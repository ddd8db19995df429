"""What the core reports about itself: the per-cycle telemetry message and the run's measurements
(docs/core-app.md, "Telemetry"). Wall and CPU clocks are read here for measurement only."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from core.controller import Command
from core.drivers.hokuyo import LaserScan
from core.drives import DriveStatus
from core.outputs import Output, Skeleton
from core.upper_body import UpperBody

if TYPE_CHECKING:
    from core.app import CoreApp


@dataclass
class Measured:
    cycles: int = 0
    cpu: list[float] = field(default_factory=list)  # main-thread CPU s per cycle
    first_wall: float = math.nan
    last_wall: float = math.nan
    first_process_cpu: float = math.nan  # s of CPU of the whole process (readers, tracker, bus) at cycle 0

    def record(self, cpu: float) -> None:
        """One cycle done, having cost `cpu` s of the main thread."""
        self.cycles += 1
        self.cpu.append(cpu)
        wall = time.monotonic()  # measurement only: the cycle rate achieved
        if self.cycles == 1:
            self.first_wall, self.first_process_cpu = wall, time.process_time()
        self.last_wall = wall

    def summary(self) -> dict[str, Any]:
        cpu = sorted(self.cpu)
        span = self.last_wall - self.first_wall
        return {"cycles": self.cycles,
                "rate_hz": (self.cycles - 1) / span if self.cycles > 1 and span > 0 else None,
                "cpu_ms_median": 1e3 * cpu[len(cpu) // 2] if cpu else None,
                "cpu_ms_p99": 1e3 * cpu[min(len(cpu) - 1, int(0.99 * len(cpu)))] if cpu else None,
                "process_cpu_share": (time.process_time() - self.first_process_cpu) / span
                if span > 0 else None}


def drive_state(s: DriveStatus) -> dict[str, Any]:
    return {"ok": s.ok, "fault": s.fault,
            "left": {"state": s.left.state, "statusword": s.left.statusword, "wheel_rad_s": s.left_speed},
            "right": {"state": s.right.state, "statusword": s.right.statusword, "wheel_rad_s": s.right_speed}}


def _nearest(scan: LaserScan) -> float | None:
    finite = scan.ranges[scan.ranges == scan.ranges]
    return float(finite.min()) if finite.size else None


def body_message(body: UpperBody, t: float) -> dict[str, Any]:
    """One depth frame's user (the tracker's result), at master time t; frame_us is the Kinect's own
    timestamp of the frame."""
    return {"t": t, "frame_us": body.timestamp_us, "tracked": body.tracked, "reason": body.reason,
            "confidence": body.confidence, "left_shoulder": body.left_shoulder,
            "right_shoulder": body.right_shoulder, "torso": body.torso, "head": body.head}


def cycle_message(app: CoreApp, hand: Any, skel: Skeleton | None, out: Output, cmd: Command,
                  status: DriveStatus, trims: list[bool], cpu: float) -> dict[str, Any]:
    ekf, lt, fusion = app.fusion.ekf, app.latest, app.fusion
    body = lt.body
    g = out.geometry
    left, right = app.drives.geometry.wheel_speeds(cmd.v, cmd.omega) if app.drives else (0.0, 0.0)
    return {
        "k": app.measured.cycles - 1,
        "hand": None if hand is None else {"position": hand, "mode": fusion.health.mode},
        "ekf": {"x": ekf.x, "P_diag": ekf.P.diagonal(), "health": dataclasses.asdict(fusion.health)},
        "skeleton": None if body is None else {**body_message(body, lt.body_t), "used": skel is not None},
        "geometry": None if g is None else {"d_sh": g.d_sh, "theta_e": g.theta_e, "theta_h": g.theta_h,
                                            "theta_v": g.theta_v},
        "outputs": {"o_s": out.o_s, "o_t": out.o_t, "o_d": out.o_d, "reason": out.reason.value,
                    "started": app.rules.started, "trims": trims},
        "controller": {"p_e": cmd.p_e, "h_e": cmd.h_e, "hold": cmd.hold},
        "command": {"v": cmd.v, "omega": cmd.omega, "left_rad_s": left, "right_rad_s": right},
        "drives": drive_state(status),
        "pose": None if lt.fix is None else {"x": lt.fix.x, "y": lt.fix.y, "h_c": lt.fix.heading,
                                             "landmark": lt.fix.landmark},
        "laser": None if lt.scan is None else {"t": lt.scan.t, "nearest": _nearest(lt.scan)},
        "streams": {n: {"lost": s.lost, "samples": s.samples, "newest": s.newest, "errors": s.errors,
                        "last_error": s.last_error, "offset": app.time.offsets.get(n, 0.0),
                        "counters": app.readers[n].counters()}
                    for n, s in app.streams.items()},
        "linkage_incomplete": lt.incomplete_linkage,
        "telemetry_dropped": app.telemetry.dropped,
        "cpu_ms": cpu * 1e3,
    }
