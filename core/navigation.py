"""The navigation's step in each control cycle: the drives' positions -> wheel odometry -> the
localiser (StarGazer fixes at their own core time) -> the mode's target -> VFH+ on the newest scan ->
(v, ω). docs/navigation.md, "In the core".

Modes (the core configuration's [navigation] mode) and what each needs for the robot to move:
- "lead" (the paper's test 3): eq. 22-23 with VFH+ on the user's outputs (VfhController.lead). Needs the
  hand (the linkage; the IMU too when it is there), the user (Kinect) and the laser; not the
  StarGazer, since h_c cancels in h_e = h_vfh - h_c (VFH+ steers in the odometric frame).
- "waypoints" (test 2): autonomous; needs the laser and the StarGazer (and the encoder board, the time
  base), not the user's streams: the lead's outputs, its start button and the grip hold nothing. It
  holds `no_fix` until the first fix, `blocked` when VFH+ finds no valley, `done` after the last lap.
- "stand" (test 1): the outputs computed and published, the drives enabled and held at zero (`stand`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from core.controller import Gains
from core.description import Control
from core.drivers.cia402 import Feedback
from core.drivers.hokuyo import LaserScan
from core.drivers.stargazer import StarGazerFix
from core.drives import WheelGeometry
from core.lead_vfh import NavCommand, VfhController
from core.localisation import Fix, Localiser
from core.navigation_config import NavigationConfig
from core.odometry import Pose2, WheelOdometry
from core.outputs import Output
from core.vfh import VfhPlus
from core.waypoints import WaypointFollower, WaypointParams

MODES = ("lead", "waypoints", "stand")
# Decision (issue 15): the IMU is not needed to lead: without it the hand's estimate is the linkage's
# alone (core.fusion's update_only, flagged in the telemetry's hand.mode), which the outputs still use.
NEEDED_FOR_MOTION = {"lead": ("encoders", "kinect", "laser"),
                     "waypoints": ("encoders", "laser", "stargazer"),
                     "stand": ()}
LASER_WINDOW = math.pi / 2.0  # rad either side of ahead: VFH+ takes the laser's -90..90 deg (sec. 4.1)


@dataclass(frozen=True)
class NavigationState:
    """What the telemetry reports of the navigation at the end of a cycle."""

    mode: str
    estimate: Pose2 | None  # the localiser's world pose of the robot (None before the first fix)
    odometry: Pose2  # the odometric pose
    h_vfh: float  # rad, odometric (NaN when blocked)
    steering: str  # VFH+'s reason
    waypoint: int | None  # index of the current goal (None outside waypoints mode and once done)
    lap: int
    done: bool
    ready: bool  # the localiser has had its first fix
    fixes: int  # fixes given to the localiser
    rejected: int
    relocated: int


def laser_window(scan: LaserScan) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The scan's beams within ±LASER_WINDOW (ranges, angles)."""
    keep = np.abs(scan.angles) <= LASER_WINDOW + 1e-9
    return scan.ranges[keep], scan.angles[keep]


class Navigation:
    """Stepped once per control cycle by the app; scans and fixes are handed over as they are released."""

    def __init__(self, mode: str, config: NavigationConfig, course: WaypointParams | None, control: Control,
                 gains: Gains, geometry: WheelGeometry, signs: tuple[int, int]) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown navigation mode {mode!r}")
        if (mode == "waypoints") != (course is not None):
            raise ValueError("a course is for the waypoints mode, and that mode needs one")
        self.mode = mode
        self.odometry = WheelOdometry(geometry, signs)
        self.localiser = Localiser(config.localisation)
        self.controller = VfhController(control, gains, VfhPlus(config.vfh))
        self.follower = WaypointFollower(course) if course is not None else None
        self.fixes = 0
        self._pending: list[Fix] = []  # released fixes not yet fused (newer than the newest odometry)
        self._scan: LaserScan | None = None  # the newest scan since the last cycle
        self._positions = (0, 0)  # the TPDO2 counts of the positions integrated last
        self._odometry_t = -math.inf  # core time of the newest odometry
        self._last_t: float | None = None  # the previous cycle's time: its SYNC sampled the feedback
        self._last: NavCommand | None = None

    @property
    def needed(self) -> tuple[str, ...]:
        """The streams whose loss holds the robot in this mode."""
        return NEEDED_FOR_MOTION[self.mode]

    def add_scan(self, scan: LaserScan) -> None:
        self._scan = scan

    def add_fix(self, t: float, fix: StarGazerFix) -> None:
        """A StarGazer fix at core time t (the time base's, not the StarGazer's result count)."""
        self._pending.append(Fix(t, fix.x, fix.y, fix.heading))

    def _feedback(self, left: Feedback, right: Feedback) -> None:
        """New positions from both drives: they were sampled at the previous cycle's SYNC (CiA 301: a
        synchronous TPDO samples at the SYNC), so the odometry is stamped with that cycle's time."""
        counts = (left.positions, right.positions)
        if self._last_t is None or counts[0] == self._positions[0] or counts[1] == self._positions[1]:
            return  # before the first SYNC, or a drive's TPDO2 has not come yet: wait for both
        self._positions = counts
        pose = self.odometry.update(left.position, right.position)
        self._odometry_t = self._last_t
        self.localiser.predict(self._odometry_t, pose, self.odometry.distance)

    def _fuse(self) -> None:
        """The fixes up to the newest odometry, each at its own time; later ones wait for the next."""
        later = []
        for f in self._pending:
            if f.t <= self._odometry_t:
                self.localiser.fix(f)
                self.fixes += 1
            else:
                later.append(f)
        self._pending = later

    def step(self, t: float, left: Feedback, right: Feedback, out: Output, hold: str) -> NavCommand:
        """Cycle at core time t: `hold` is the app's reason to forbid motion ("" if none)."""
        self._feedback(left, right)
        self._fuse()
        self._last_t = t
        pose = self.odometry.pose
        ranges, angles = laser_window(self._scan) if self._scan is not None else (None, None)
        self._scan = None
        vfh = self.controller
        if self.mode == "lead":
            cmd = vfh.lead(out.o_s, out.o_t, out.o_d, hold, pose, ranges, angles)
        elif self.mode == "stand":
            cmd = vfh.step(pose, ranges, angles, pose.heading, 0.0, hold or "stand")
        elif not self.localiser.ready:
            cmd = vfh.step(pose, ranges, angles, pose.heading, 0.0, hold or "no_fix")
        else:
            assert self.follower is not None
            bearing = self.follower.update(self.localiser.pose(pose))
            cmd = vfh.waypoint(bearing, self.localiser.transform(), self.follower.params.speed, pose,
                               ranges, angles, hold)
        self._last = cmd
        return cmd

    def halt(self) -> None:
        """The drives were stopped outside the navigation (a fault): the ramps restart from rest."""
        self.controller.ramps.halt()

    def state(self) -> NavigationState:
        loc, f, cmd = self.localiser, self.follower, self._last
        pose = self.odometry.pose
        return NavigationState(
            self.mode, loc.pose(pose) if loc.ready else None, pose,
            math.nan if cmd is None else cmd.h_vfh, "" if cmd is None else cmd.steering.reason,
            None if f is None or f.done else f.index, 0 if f is None else f.lap, f is not None and f.done,
            loc.ready, self.fixes, loc.rejected, loc.relocated)
