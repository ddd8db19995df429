"""A pure-Python closed loop for the navigation (test 2): a unicycle robot that follows (v, ω) exactly,
wheel encoders with a slightly wrong wheel radius, the laser's -90..90 deg scan at 40 Hz from the
world's analytic ray caster against the lab's four cylinders (the paper names no walls), and StarGazer
fixes at 10 Hz from landmarks hung with alignment errors (the cause of Figure 13's cut track)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from core import description
from core.controller import Gains
from core.drives import WheelGeometry
from core.lead_vfh import NavCommand, VfhController
from core.localisation import Fix, Localiser
from core.navigation_config import NavigationConfig
from core.odometry import Pose2, WheelOdometry, arc
from core.vfh import VfhPlus
from core.waypoints import WaypointFollower, WaypointParams
from hil.scenarios import paper_test_2
from pybullet_world.lab import CYLINDER_HEIGHT, CYLINDER_RADIUS, CYLINDERS
from pybullet_world.raycast import Scene, planar_directions

DESC = description.load()
NAV = NavigationConfig.from_description(DESC)
COURSE = WaypointParams.course(paper_test_2.WAYPOINTS, paper_test_2.LAPS, NAV.following)  # test 2
GEOMETRY = WheelGeometry.from_description(DESC)
LASER_ANGLES = np.radians(np.arange(-90.0, 90.0 + 1e-9, 0.25))  # 721 steps of the UTM-30LX
LASER_PERIOD = 0.025  # s
FIX_PERIOD = 0.1  # s
LANDMARKS = [(1.0 + i, 1.5 + j) for j in range(4) for i in range(4)]


def lab_scene() -> Scene:
    scene = Scene()
    for x, y in CYLINDERS:
        scene.add_cylinder((x, y, 0.0), (x, y, CYLINDER_HEIGHT), CYLINDER_RADIUS)
    return scene


def clearance(x: float, y: float) -> float:
    """m between the robot's disc (robot.toml's diameter) and the nearest cylinder's surface."""
    r = DESC.base.diameter / 2.0
    return min(math.hypot(x - cx, y - cy) - CYLINDER_RADIUS - r for cx, cy in CYLINDERS)


@dataclass
class Run:
    truth: list[Pose2] = field(default_factory=list)
    estimate: list[Pose2] = field(default_factory=list)
    fix_offsets: list[tuple[int, float, float]] = field(default_factory=list)  # landmark, fix - truth (m)
    misreads: int = 0  # fixes through a wrong landmark id
    clearance: list[float] = field(default_factory=list)
    reached_truth: list[float] = field(default_factory=list)  # m, truth from the point when reached
    commands: list[NavCommand] = field(default_factory=list)
    localiser: Localiser | None = None
    follower: WaypointFollower | None = None

    def errors(self) -> list[float]:
        """m, the estimate against the truth at each cycle."""
        return [math.hypot(e.x - t.x, e.y - t.y) for e, t in zip(self.estimate, self.truth, strict=True)]

    def estimate_steps(self) -> list[float]:
        """m, how far the estimate's error moves from one cycle to the next (its track's jumps)."""
        d = [(e.x - t.x, e.y - t.y) for e, t in zip(self.estimate, self.truth, strict=True)]
        return [math.dist(a, b) for a, b in itertools.pairwise(d)]

    def fix_jumps(self) -> list[float]:
        """m, how far the fixes' error moves where the landmark in view changes (Figure 13's cuts)."""
        f = self.fix_offsets
        return [math.dist(a[1:], b[1:]) for a, b in itertools.pairwise(f) if a[0] != b[0]]


def run_course(seed: int = 0, *, alignment_xy: float = 0.06, alignment_deg: float = 1.5,
               wheel_error: float = 0.005, misread: float = 0.02, max_time: float = 300.0) -> Run:
    """`misread`: the share of fixes (after the first) that name a neighbouring landmark's id."""
    rng = np.random.default_rng(seed)
    control = DESC.control
    dt = 1.0 / control.rate_hz
    scene = lab_scene()
    # each landmark hangs off its map pose by (dx, dy, dyaw): a fix through it is off by the same
    errors = [(rng.uniform(-1, 1) * alignment_xy, rng.uniform(-1, 1) * alignment_xy,
               math.radians(rng.uniform(-1, 1) * alignment_deg)) for _ in LANDMARKS]
    truth = Pose2(1.0, 1.5, math.pi / 2)  # the first point, facing the second
    odometry = WheelOdometry(GEOMETRY)
    counts = [0.0, 0.0]  # true motor increments of each wheel
    counts_per_m = GEOMETRY.gear_ratio * GEOMETRY.encoder_counts / (2 * math.pi * GEOMETRY.wheel_radius)
    localiser = Localiser(NAV.localisation)
    follower = WaypointFollower(COURSE)
    nav = VfhController(control, Gains(speed=1.0, turn=1.5), VfhPlus(NAV.vfh))
    out = Run(localiser=localiser, follower=follower)
    v = w = 0.0
    next_scan = next_fix = 0.0
    for k in range(round(max_time / dt)):
        t = k * dt
        # the wheels turned over the last cycle; the encoders count with a wheel a little larger
        half = GEOMETRY.track_width / 2
        counts[0] += (v - w * half) * dt * counts_per_m * (1.0 + wheel_error)
        counts[1] += (v + w * half) * dt * counts_per_m * (1.0 - wheel_error)
        odo = odometry.update(round(counts[0]) % (1 << 32), round(counts[1]) % (1 << 32))
        localiser.predict(t, odo, odometry.distance)
        if t >= next_fix - 1e-9:
            next_fix += FIX_PERIOD
            landmark, fix = _fix(truth, errors, rng, t)
            if localiser.ready and rng.random() < misread:  # the fix lands ~1 m off: an outlier
                wrong = LANDMARKS[int(rng.integers(len(LANDMARKS)))]
                mx, my = LANDMARKS[landmark]
                fix = Fix(fix.t, fix.x + wrong[0] - mx, fix.y + wrong[1] - my, fix.heading)
                out.misreads += wrong != (mx, my)
            else:
                out.fix_offsets.append((landmark, fix.x - truth.x, fix.y - truth.y))
            localiser.fix(fix)
        ranges = None
        if t >= next_scan - 1e-9:
            next_scan += LASER_PERIOD
            ranges = _scan(scene, truth, rng)
        if not localiser.ready:
            cmd = nav.step(odo, ranges, LASER_ANGLES, odo.heading, 0.0, "no_fix")
        else:
            world = localiser.pose(odo)
            before = len(follower.reached)
            bearing = follower.update(world)
            for reached in follower.reached[before:]:
                goal = COURSE.points[reached.index]
                out.reached_truth.append(math.hypot(truth.x - goal[0], truth.y - goal[1]))
            cmd = nav.waypoint(bearing, localiser.transform(), COURSE.speed, odo, ranges, LASER_ANGLES)
            out.estimate.append(world)
            out.truth.append(truth)
            out.clearance.append(clearance(truth.x, truth.y))
            if follower.done and cmd.v == 0.0 and cmd.omega == 0.0:
                break
        out.commands.append(cmd)
        v, w = cmd.v, cmd.omega
        truth = arc(truth, v * dt, w * dt)  # the unicycle follows the command exactly over the cycle
    return out


def _fix(truth: Pose2, errors: list[tuple[float, float, float]], rng: np.random.Generator,
         t: float) -> tuple[int, Fix]:
    """The StarGazer's fix through the landmark nearest overhead (the sensor is at the robot's centre):
    the pose in the landmark's true frame, read as if the landmark hung where the map says."""
    i = min(range(len(LANDMARKS)), key=lambda j: math.dist(LANDMARKS[j], (truth.x, truth.y)))
    (mx, my), (ex, ey, eh) = LANDMARKS[i], errors[i]
    # robot relative to the map pose, turned and shifted by the landmark's error about its centre
    c, s = math.cos(eh), math.sin(eh)
    rx, ry = truth.x - mx - ex, truth.y - my - ey
    x, y = mx + c * rx + s * ry, my - s * rx + c * ry
    return i, Fix(t, x + rng.normal(0, 0.01), y + rng.normal(0, 0.01),
                  truth.heading - eh + math.radians(rng.normal(0, 0.3)))


def _scan(scene: Scene, truth: Pose2, rng: np.random.Generator) -> NDArray[np.float64]:
    lx, ly = DESC.laser.xyz[0], DESC.laser.xyz[1]
    laser = truth.compose(Pose2(float(lx), float(ly), 0.0))
    origin = (laser.x, laser.y, float(DESC.laser.xyz[2]))
    r = scene.cast(origin, planar_directions(LASER_ANGLES + laser.heading), max_range=30.0)
    return r + rng.normal(0.0, 0.01, r.shape)  # the UTM-30LX's +-30 mm
