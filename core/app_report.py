"""What the core reports about itself: the per-cycle telemetry message and the run's measurements
(docs/core-app.md, "Telemetry"). Wall and CPU clocks are read here for measurement only."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from core.controller import Command
from core.cycle import Stream
from core.drivers.hokuyo import LaserScan
from core.drivers.stargazer import StarGazerFix
from core.drives import DriveStatus
from core.fusion import Health
from core.navigation import NavigationState
from core.odometry import Pose2
from core.outputs import Output, Skeleton
from core.upper_body import UpperBody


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


def _pose(p: Pose2) -> dict[str, float]:
    return {"x": p.x, "y": p.y, "heading": p.heading}


def navigation_message(n: NavigationState) -> dict[str, Any]:
    """The navigation's part of a cycle's telemetry (docs/core-app.md, "Telemetry")."""
    return {"mode": n.mode, "estimate": None if n.estimate is None else _pose(n.estimate),
            "odometry": _pose(n.odometry), "h_vfh": n.h_vfh, "steering": n.steering, "waypoint": n.waypoint,
            "lap": n.lap, "done": n.done, "localiser": {
                "ready": n.ready, "fixes": n.fixes, "rejected": n.rejected, "relocated": n.relocated}}


def body_message(body: UpperBody, t: float) -> dict[str, Any]:
    """One depth frame's user (the tracker's result), at master time t; frame_us is the Kinect's own
    timestamp of the frame."""
    return {"t": t, "frame_us": body.timestamp_us, "tracked": body.tracked, "reason": body.reason,
            "confidence": body.confidence, "left_shoulder": body.left_shoulder,
            "right_shoulder": body.right_shoulder, "torso": body.torso, "head": body.head}


@dataclass(frozen=True)
class CycleSnapshot:
    """What one cycle's telemetry reports: the core's state at the end of cycle k, taken by the app."""

    k: int
    hand: Any  # the hand's position, or None
    skeleton: Skeleton | None  # the skeleton the cycle used
    skeleton_carried: bool  # it was the last one the Kinect gave, carried on the hand (core.skeleton_coast)
    out: Output
    cmd: Command
    status: DriveStatus
    trims: list[bool]
    cpu: float  # s of the main thread's CPU
    ekf_x: np.ndarray
    ekf_p_diag: np.ndarray
    health: Health
    started: bool
    wheel_speeds: tuple[float, float]  # the command's, rad/s (left, right)
    body: UpperBody | None
    body_t: float
    fix: StarGazerFix | None
    scan: LaserScan | None
    incomplete_linkage: int
    streams: Mapping[str, Stream]
    offsets: Mapping[str, float]
    counters: Mapping[str, dict[str, Any]]
    telemetry_dropped: int
    navigation: NavigationState


def _carried(s: CycleSnapshot) -> dict[str, Any]:
    """The joints of a skeleton carried on the hand, in place of the tracker's (it had none): what the
    cycle used (/core/body has each frame as the tracker saw it)."""
    if not s.skeleton_carried or s.skeleton is None:
        return {}
    k = s.skeleton
    return {"left_shoulder": k.left_shoulder, "right_shoulder": k.right_shoulder, "torso": k.torso}


def cycle_message(s: CycleSnapshot) -> dict[str, Any]:
    out, cmd, body, g = s.out, s.cmd, s.body, s.out.geometry
    left, right = s.wheel_speeds
    return {
        "k": s.k,
        "hand": None if s.hand is None else {"position": s.hand, "mode": s.health.mode},
        "ekf": {"x": s.ekf_x, "P_diag": s.ekf_p_diag, "health": dataclasses.asdict(s.health)},
        "skeleton": None if body is None else {**body_message(body, s.body_t), **_carried(s),
                                               "used": s.skeleton is not None,
                                               "carried": s.skeleton_carried},
        "geometry": None if g is None else {"d_sh": g.d_sh, "theta_e": g.theta_e, "theta_h": g.theta_h,
                                            "theta_v": g.theta_v},
        "outputs": {"o_s": out.o_s, "o_t": out.o_t, "o_d": out.o_d, "reason": out.reason.value,
                    "started": s.started, "trims": s.trims},
        "controller": {"p_e": cmd.p_e, "h_e": cmd.h_e, "hold": cmd.hold},
        "navigation": navigation_message(s.navigation),
        "command": {"v": cmd.v, "omega": cmd.omega, "left_rad_s": left, "right_rad_s": right},
        "drives": drive_state(s.status),
        "pose": None if s.fix is None else {"x": s.fix.x, "y": s.fix.y, "h_c": s.fix.heading,
                                            "landmark": s.fix.landmark},
        "laser": None if s.scan is None else {"t": s.scan.t, "nearest": _nearest(s.scan)},
        "streams": {n: {"lost": st.lost, "samples": st.samples, "newest": st.newest, "errors": st.errors,
                        "last_error": st.last_error, "offset": s.offsets.get(n, 0.0),
                        "counters": s.counters[n]}
                    for n, st in s.streams.items()},
        "linkage_incomplete": s.incomplete_linkage,
        "telemetry_dropped": s.telemetry_dropped,
        "cpu_ms": s.cpu * 1e3,
    }
