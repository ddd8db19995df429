"""VFH+ (Ulrich & Borenstein 1998), as sec. 4.1 uses it: laser scan -> certainty grid -> primary polar
histogram (cells enlarged by the robot's radius plus a safety distance) -> binary histogram (two
thresholds, hysteresis) -> masked histogram (the robot's turning circles at its speed) -> the valley
candidate of least cost over the target, current and previous directions: h_vfh, or "blocked".

Everything in the robot's odometric frame; sector k is the direction k * alpha. The choices the papers
leave open are in docs/navigation.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from core.config import Section
from core.description import RobotDescription, wrap_pi
from core.odometry import Pose2
from core.vfh_grid import CertaintyGrid


@dataclass(frozen=True)
class VfhParams:
    cell: float  # m, the grid's cell size
    cells: int  # cells across the active window (odd: the robot's cell is its centre)
    sector: float  # rad, alpha: the polar histogram's angular resolution
    robot_radius: float  # m, r_r: half the base's diameter (robot.toml [base] diameter)
    safety_distance: float  # m, d_s: added to r_r for the enlargement r_r+s
    c_max: int  # certainty of a sure cell (HIMM)
    hit: int  # certainty added to a cell with an echo, per scan
    miss: int  # certainty taken from a cell a beam crossed, per scan
    magnitude_a: float  # a of m = c^2 (a - b d^2); b follows from a - b d_max^2 = 1
    threshold_low: float  # tau_low: a sector below it is free
    threshold_high: float  # tau_high: a sector above it is blocked; between, it keeps its state
    mask_certainty: int  # a cell above this certainty can close a turning circle (masked histogram)
    wide_valley: int  # s_max, sectors: a wider valley gives candidates s_max/2 inside each border
    mu_target: float  # mu_1: cost weight of the distance to the target direction
    mu_current: float  # mu_2: ... to the robot's current heading
    mu_previous: float  # mu_3: ... to the previously chosen direction
    laser_xy: tuple[float, float]  # m, the laser in the robot frame (robot.toml [laser] xyz)
    max_turn_rate: float  # rad/s, for the turning radius v / omega_max (robot.toml [control])

    @property
    def n_sectors(self) -> int:
        return round(2.0 * math.pi / self.sector)

    @property
    def enlarged(self) -> float:
        """r_r+s: the robot's radius plus the safety distance."""
        return self.robot_radius + self.safety_distance

    @classmethod
    def from_section(cls, sec: Section, desc: RobotDescription) -> VfhParams:
        window = sec.number("window", min=0.5, max=30.0)  # m: the laser's 30 m
        cell = sec.number("cell", min=0.01, max=window / 3.0)
        cells = round(window / cell)
        sector = sec.number("sector_deg", min=0.5, max=45.0)
        if abs(360.0 / sector - round(360.0 / sector)) > 1e-9:
            raise sec.error("sector_deg", "must divide 360 degrees")
        low = sec.number("threshold_low", min=0.0, max=1e9)  # sums of c^2 (a - b d^2) over a window
        p = cls(cell=cell, cells=cells + 1 - cells % 2, sector=math.radians(sector),
                robot_radius=desc.base.diameter / 2.0,
                safety_distance=sec.number("safety_distance", min=0.0, max=5.0),
                c_max=sec.integer("c_max", min=1, max=255), hit=sec.integer("hit", min=1, max=255),  # HIMM
                miss=sec.integer("miss", min=0, max=255),
                magnitude_a=sec.number("magnitude_a", min=1.0, max=1e3),
                threshold_low=low, threshold_high=sec.number("threshold_high", min=low, max=1e9),
                mask_certainty=sec.integer("mask_certainty", min=0, max=255),
                wide_valley=sec.integer("wide_valley", min=1, max=720),  # sectors
                mu_target=sec.number("mu_target", min=0.0, max=1e3),
                mu_current=sec.number("mu_current", min=0.0, max=1e3),
                mu_previous=sec.number("mu_previous", min=0.0, max=1e3),
                laser_xy=(float(desc.laser.xyz[0]), float(desc.laser.xyz[1])),
                max_turn_rate=desc.control.max_turn_rate)
        if p.mu_target <= p.mu_current + p.mu_previous:
            raise sec.error("mu_target", "must exceed mu_current + mu_previous (VFH+'s goal-oriented rule)")
        sec.finish()
        return p


@dataclass(frozen=True)
class Steering:
    direction: float  # h_vfh, rad in the odometric frame (NaN when blocked)
    sector: float  # the chosen direction in sectors (NaN when blocked)
    reason: str  # "target", "valley_border", "narrow_valley" or "blocked" (no valley: stop)


def primary_histogram(c: NDArray[np.int16], dx: NDArray[np.float64], dy: NDArray[np.float64],
                      p: VfhParams) -> NDArray[np.float64]:
    """H^p: each cell's magnitude c^2 (a - b d^2) over every sector within its enlargement angle
    gamma = asin(r_r+s / d) of its direction (half the circle for a cell within r_r+s)."""
    active = c > 0
    cv = c[active].astype(np.float64)
    x, y = dx[active], dy[active]
    d2 = x * x + y * y
    d_max2 = 2.0 * (p.cells // 2 * p.cell) ** 2
    b = (p.magnitude_a - 1.0) / d_max2
    m = cv * cv * (p.magnitude_a - b * d2)
    beta = np.arctan2(y, x)
    gamma = np.arcsin(np.minimum(1.0, p.enlarged / np.maximum(np.sqrt(d2), 1e-9)))
    # each cell covers the sectors lo..hi (k alpha within beta +- gamma, at most half the circle): a
    # difference array over two turns, summed and folded, costs O(cells + sectors), not their product
    n = p.n_sectors
    lo = np.ceil((beta - gamma) / p.sector)
    count = np.floor((beta + gamma) / p.sector) - lo + 1.0
    start = np.remainder(lo, n).astype(np.intp)
    diff = (np.bincount(start, m, 2 * n + 1)
            - np.bincount(start + np.maximum(count, 0.0).astype(np.intp), m, 2 * n + 1))
    acc = np.cumsum(diff[:2 * n])
    result: NDArray[np.float64] = acc[:n] + acc[n:]
    return result


def binary_histogram(primary: NDArray[np.float64], previous: NDArray[np.bool_], low: float,
                     high: float) -> NDArray[np.bool_]:
    """H^b (True = blocked): above `high` blocked, below `low` free, in between as it was."""
    out: NDArray[np.bool_] = np.where(primary > high, True, np.where(primary < low, False, previous))
    return out


def masked_histogram(binary: NDArray[np.bool_], c: NDArray[np.int16], dx: NDArray[np.float64],
                     dy: NDArray[np.float64], heading: float, speed: float,
                     p: VfhParams) -> NDArray[np.bool_]:
    """H^m (True = blocked): a sector is free if H^b is free and the robot can turn to it, i.e. it lies
    between the limits phi_r and phi_l that obstacle cells inside the enlarged turning circles set."""
    r = max(speed, 0.0) / p.max_turn_rate  # the tightest circle at this speed
    sure = c > p.mask_certainty
    x, y = dx[sure], dy[sure]
    rel = np.remainder(np.arctan2(y, x) - heading + math.pi, 2.0 * math.pi) - math.pi
    reach2 = (r + p.enlarged) ** 2
    sh, ch = math.sin(heading), math.cos(heading)
    right = (rel < 0) & ((x - r * sh) ** 2 + (y + r * ch) ** 2 < reach2)
    left = (rel > 0) & ((x + r * sh) ** 2 + (y - r * ch) ** 2 < reach2)
    phi_r = float(rel[right].max()) if right.any() else -math.pi
    phi_l = float(rel[left].min()) if left.any() else math.pi
    k_rel = np.remainder(np.arange(p.n_sectors) * p.sector - heading + math.pi, 2.0 * math.pi) - math.pi
    # straight back (-pi) is reachable turning either way while that side has no limit: the base turns
    # in place (VFH+'s phi_b = theta + pi would close it even in free space)
    no_right, no_left = not right.any(), not left.any()
    reachable = np.where(k_rel < 0, (k_rel > phi_r) | no_right, (k_rel < phi_l) | no_left)
    reachable |= (k_rel == -math.pi) & no_left
    out: NDArray[np.bool_] = binary | ~reachable
    return out


def sector_distance(a: float, b: float, n: int) -> float:
    """Delta(c1, c2): the angle between two directions in sectors, the short way round."""
    d = abs(a - b) % n
    return min(d, n - d)


def select(blocked: NDArray[np.bool_], target: float, current: float, previous: float,
           p: VfhParams) -> tuple[float, str]:
    """The valley candidate of least cost g = mu_1 D(c, k_t) + mu_2 D(c, theta) + mu_3 D(c, k_prev);
    directions in (fractional) sectors. (nan, "blocked") if every sector is blocked."""
    n = blocked.size
    if blocked.all():
        return math.nan, "blocked"
    candidates: list[tuple[float, str]] = []
    if not blocked.any():
        candidates.append((target % n, "target"))
    else:
        start = int(np.argmax(blocked))  # unroll the circle from a blocked sector
        free = ~np.roll(blocked, -start)
        edges = np.diff(np.concatenate(([0], free.astype(np.int8), [0])))
        for k_r, k_l in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True):
            right, left = float(k_r + start), float(k_l + start)
            if k_l - k_r + 1 > p.wide_valley:
                c_r, c_l = right + p.wide_valley / 2.0, left - p.wide_valley / 2.0
                candidates += [(c_r % n, "valley_border"), (c_l % n, "valley_border")]
                t = c_r + (target - c_r) % n  # the target unrolled to at or after c_r
                if t <= c_l:
                    candidates.append((t % n, "target"))
            else:
                candidates.append((((right + left) / 2.0) % n, "narrow_valley"))

    def cost(cand: tuple[float, str]) -> float:
        c = cand[0]
        return (p.mu_target * sector_distance(c, target, n) + p.mu_current * sector_distance(c, current, n)
                + p.mu_previous * sector_distance(c, previous, n))

    return min(candidates, key=cost)


class VfhPlus:
    """One step per control cycle: the newest scan (or none) in, the steering direction out."""

    def __init__(self, params: VfhParams) -> None:
        self.params = params
        self.grid = CertaintyGrid(params.cells, params.cell, params.c_max, params.hit, params.miss)
        n = params.n_sectors
        self.primary = np.zeros(n)
        self.binary = np.zeros(n, bool)
        self.masked = np.zeros(n, bool)
        self.previous: float | None = None  # the last chosen direction, sectors

    def step(self, pose: Pose2, ranges: NDArray[np.float64] | None, angles: NDArray[np.float64] | None,
             target_direction: float, speed: float) -> Steering:
        """`pose` odometric; `ranges`/`angles` the laser's newest scan (its frame), None if no new scan;
        `target_direction` rad in the odometric frame; `speed` m/s, the robot's forward speed now."""
        p = self.params
        self.grid.recentre(pose.x, pose.y)
        if ranges is not None and angles is not None:
            laser = pose.compose(Pose2(p.laser_xy[0], p.laser_xy[1], 0.0))
            self.grid.update(laser.x, laser.y, laser.heading, ranges, angles)
        cx, cy = self.grid.centres()
        dx, dy = cx - pose.x, cy - pose.y
        self.primary = primary_histogram(self.grid.c, dx, dy, p)
        self.binary = binary_histogram(self.primary, self.binary, p.threshold_low, p.threshold_high)
        self.masked = masked_histogram(self.binary, self.grid.c, dx, dy, pose.heading, speed, p)
        current = pose.heading / p.sector
        previous = current if self.previous is None else self.previous
        chosen, reason = select(self.masked, target_direction / p.sector, current, previous, p)
        if math.isnan(chosen):
            return Steering(math.nan, math.nan, reason)
        self.previous = chosen
        return Steering(wrap_pi(chosen * p.sector), chosen, reason)
