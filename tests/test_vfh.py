"""VFH+ (core/vfh.py, core/vfh_grid.py): never into a blocked sector, straight at the target in free
space, the binary histogram's hysteresis, the turning-circle mask, the grid moving with the robot."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core import description
from core.config import ConfigError
from core.description import wrap_pi
from core.navigation_config import NavigationConfig
from core.odometry import Pose2
from core.vfh import VfhPlus, binary_histogram, masked_histogram, primary_histogram, select
from core.vfh_grid import CertaintyGrid
from pybullet_world.raycast import Scene, planar_directions

DESC = description.load()
P = NavigationConfig.from_description(DESC).vfh
N = P.n_sectors
ANGLES = np.radians(np.arange(-90.0, 90.0 + 1e-9, 0.25))
NO_ECHO = np.full(ANGLES.size, np.inf)

angle = st.floats(-math.pi, math.pi)
speed = st.floats(0.0, DESC.control.max_speed)
obstacle = st.tuples(st.floats(-1.6, 1.6), st.floats(-1.6, 1.6), st.floats(0.03, 0.4))


def scan(scene: Scene, pose: Pose2) -> np.ndarray:
    laser = pose.compose(Pose2(*P.laser_xy, 0.0))
    return scene.cast((laser.x, laser.y, 0.3), planar_directions(ANGLES + laser.heading), max_range=30.0)


def scene_of(obstacles: list[tuple[float, float, float]], pose: Pose2) -> Scene:
    s = Scene()
    for dx, dy, r in obstacles:
        s.add_cylinder((pose.x + dx, pose.y + dy, 0.0), (pose.x + dx, pose.y + dy, 1.0), r)
    return s


def window(cells: list[tuple[int, int, int]], fx: float,
           fy: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A grid holding `cells` (i, j, certainty) and each cell centre's offset from a robot at (fx, fy)
    inside the centre cell."""
    c = np.zeros((P.cells, P.cells), np.int16)
    for i, j, v in cells:
        c[i, j] = v
    coords = (np.arange(P.cells) - P.cells // 2 + 0.5) * P.cell
    return c, np.broadcast_to(coords[:, None] - fx, c.shape), np.broadcast_to(coords[None, :] - fy, c.shape)


def sectors_of(steer_sector: float) -> set[int]:
    """The sectors a (fractional) chosen direction lies in: both neighbours of a half sector."""
    return {math.floor(steer_sector) % N, math.ceil(steer_sector) % N}


@settings(max_examples=60, deadline=None)
@given(st.lists(obstacle, min_size=1, max_size=6), angle, angle, speed, st.integers(1, 6))
def test_never_steers_into_a_blocked_sector(obstacles: list[tuple[float, float, float]], heading: float,
                                            target: float, v: float, scans: int) -> None:
    pose = Pose2(0.37, -1.23, heading)
    scene = scene_of(obstacles, pose)
    vfh = VfhPlus(P)
    for _ in range(scans):
        steer = vfh.step(pose, scan(scene, pose), ANGLES, target, v)
    if steer.reason == "blocked":
        assert vfh.masked.all() and math.isnan(steer.direction)
        return
    for k in sectors_of(steer.sector):
        assert not vfh.binary[k] and not vfh.masked[k]
    assert steer.direction == pytest.approx(wrap_pi(steer.sector * P.sector), abs=1e-12)


@settings(max_examples=100, deadline=None)
@given(st.floats(-50.0, 50.0), st.floats(-50.0, 50.0), angle, angle, speed)
def test_free_space_steers_at_the_target(x: float, y: float, heading: float, target: float, v: float) -> None:
    vfh = VfhPlus(P)
    for _ in range(3):
        steer = vfh.step(Pose2(x, y, heading), NO_ECHO, ANGLES, target, v)
    assert steer.reason == "target"
    assert abs(wrap_pi(steer.direction - target)) < 1e-9


@given(st.lists(st.tuples(st.floats(0.0, 1e4), st.booleans()), min_size=1, max_size=72),
       st.floats(0.0, 5e3), st.floats(0.0, 5e3))
def test_binary_histogram_hysteresis(cells: list[tuple[float, bool]], t1: float, t2: float) -> None:
    low, high = min(t1, t2), max(t1, t2)
    primary = np.array([p for p, _ in cells])
    previous = np.array([b for _, b in cells])
    out = binary_histogram(primary, previous, low, high)
    for p, before, after in zip(primary, previous, out, strict=True):
        if p > high:
            assert after
        elif p < low:
            assert not after
        else:
            assert after == before  # between the thresholds: the previous state


def test_a_fading_obstacle_stays_blocked_until_below_the_low_threshold() -> None:
    vfh = VfhPlus(P)
    pose = Pose2(0.05, 0.05, 0.0)
    vfh.grid.recentre(pose.x, pose.y)
    centre = P.cells // 2
    ahead = (centre + 10, centre)  # one cell 1 m straight ahead
    states = []
    for c in range(P.c_max, -1, -1):
        vfh.grid.c[ahead] = c
        vfh.step(pose, None, None, 0.0, 0.0)
        states.append((float(vfh.primary[0]), bool(vfh.binary[0])))
    assert states[0][1]  # a sure cell 1 m ahead blocks
    band = [s for s in states if P.threshold_low <= s[0] <= P.threshold_high]
    assert band and all(blocked for _, blocked in band)  # faded into the band: still blocked
    assert not states[-1][1]
    first_free = next(i for i, s in enumerate(states) if not s[1])
    assert states[first_free][0] < P.threshold_low


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, P.cells - 1), st.integers(0, P.cells - 1), st.integers(0, P.c_max)),
                min_size=1, max_size=30), angle, speed, st.floats(0.0, 0.099), st.floats(0.0, 0.099))
def test_masked_sectors_respect_the_turning_circles(cells: list[tuple[int, int, int]], heading: float,
                                                    v: float, fx: float, fy: float) -> None:
    """A sure cell inside the enlarged circle the robot would sweep turning right (left) at full rate at
    its speed closes every direction from it round to the back on that side; nothing else is closed
    (straight back stays open while either side has no such cell)."""
    c, dx, dy = window(cells, fx, fy)
    masked = masked_histogram(np.zeros(N, bool), c, dx, dy, heading, v, P)
    r = v / P.max_turn_rate
    right_centre = (r * math.sin(heading), -r * math.cos(heading))
    left_centre = (-r * math.sin(heading), r * math.cos(heading))
    phi_r, phi_l = -math.pi, math.pi
    for i in range(P.cells):
        for j in range(P.cells):
            if c[i, j] <= P.mask_certainty:
                continue
            x, y = float(dx[i, j]), float(dy[i, j])
            rel = wrap_pi(math.atan2(y, x) - heading)
            if rel < 0 and math.dist((x, y), right_centre) < r + P.enlarged:
                phi_r = max(phi_r, rel)
            if rel > 0 and math.dist((x, y), left_centre) < r + P.enlarged:
                phi_l = min(phi_l, rel)
    for k in range(N):
        rel_k = (k * P.sector - heading + math.pi) % (2 * math.pi) - math.pi  # straight back is -pi
        by_right = rel_k <= 0 and (phi_r < rel_k or phi_r == -math.pi)  # no limit: turn in place
        by_left = (rel_k >= 0 and (rel_k < phi_l or phi_l == math.pi)) or (rel_k == -math.pi
                                                                          and phi_l == math.pi)
        limits = [phi for phi in (phi_r, phi_l) if abs(phi) < math.pi]  # those a cell set
        if any(abs(rel_k - phi) < 1e-9 for phi in limits):
            continue  # the sector's direction is the limit's to rounding: either answer is right
        assert masked[k] == (not (by_right or by_left)), (k, rel_k, phi_r, phi_l)


def test_a_narrow_valley_gives_its_centre_and_a_wide_one_its_borders_or_the_target() -> None:
    blocked = np.ones(N, bool)
    blocked[10:14] = False  # 4 sectors: narrow
    assert select(blocked, 30.0, 30.0, 30.0, P) == (11.5, "narrow_valley")
    blocked[:] = True
    blocked[20:50] = False  # 30 sectors: wide; target inside, far from the borders
    assert select(blocked, 35.0, 0.0, 0.0, P) == (35.0, "target")
    assert select(blocked, 22.0, 22.0, 22.0, P) == (20 + P.wide_valley / 2, "valley_border")
    blocked[:] = True
    assert math.isnan(select(blocked, 0.0, 0.0, 0.0, P)[0])


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)), min_size=1, max_size=20),
       st.floats(-20.0, 20.0), st.floats(-20.0, 20.0))
def test_the_grid_moves_with_the_robot_and_keeps_what_stays_in_its_window(moves: list[tuple[float, float]],
                                                                         x0: float, y0: float) -> None:
    grid = CertaintyGrid(P.cells, P.cell, P.c_max, P.hit, P.miss)
    grid.recentre(x0, y0)
    rng = np.random.default_rng(0)
    grid.c[:] = rng.integers(0, P.c_max + 1, grid.c.shape)
    cx, cy = grid.centres()
    before = {(round(float(a) / P.cell - 0.5), round(float(b) / P.cell - 0.5)): int(v)
              for a, b, v in zip(cx.ravel(), cy.ravel(), grid.c.ravel(), strict=True)}
    x, y = x0, y0
    for mx, my in moves:
        x, y = x + mx, y + my
        grid.recentre(x, y)
    cx, cy = grid.centres()
    for a, b, v in zip(cx.ravel(), cy.ravel(), grid.c.ravel(), strict=True):
        key = (round(float(a) / P.cell - 0.5), round(float(b) / P.cell - 0.5))
        # a cell that never left the window keeps its certainty; one that left it, or is new, is 0
        if v:
            assert before.get(key) == v
    robot_cell = (math.floor(x / P.cell) - grid.origin[0], math.floor(y / P.cell) - grid.origin[1])
    assert robot_cell == (P.cells // 2, P.cells // 2)


def test_a_scan_marks_its_echo_and_clears_the_cells_before_it() -> None:
    grid = CertaintyGrid(P.cells, P.cell, P.c_max, P.hit, P.miss)
    grid.recentre(0.05, 0.05)
    grid.c[:] = 5
    grid.update(0.05, 0.05, 0.0, np.array([1.0]), np.array([0.0]))
    centre = P.cells // 2
    assert grid.c[centre + 10, centre] == 5 + P.hit  # the echo's cell
    assert all(grid.c[centre + k, centre] == 5 - P.miss for k in range(0, 10))  # the beam crossed them
    assert grid.c[centre + 11, centre] == 5  # beyond the echo: unseen


def test_the_parameters_name_file_and_key(tmp_path: Path) -> None:
    text = description.DEFAULT_PATH.read_text()
    bad = tmp_path / "robot.toml"

    def load(changed: str) -> None:
        bad.write_text(changed)
        NavigationConfig.from_description(description.load(bad))

    with pytest.raises(ConfigError, match=r"robot\.toml: vfh\.mu_target"):
        load(text.replace("mu_target = 5.0", "mu_target = 3.0"))
    with pytest.raises(ConfigError, match=r"vfh\.sectors: unknown key"):
        load(text.replace("[vfh]", "[vfh]\nsectors = 3"))
    with pytest.raises(ConfigError, match=r"vfh\.sector_deg: must divide 360"):
        load(text.replace("sector_deg = 5.0", "sector_deg = 7.0"))
    assert (P.cells, N, P.enlarged) == (31, 72, 0.5)  # the paper's 3 x 3 m window, 0.4 m + 0.1 m


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.integers(0, P.cells - 1), st.integers(0, P.cells - 1), st.integers(1, P.c_max)),
                min_size=1, max_size=40), st.floats(0.0, 0.099), st.floats(0.0, 0.099))
def test_the_primary_histogram_is_the_sum_over_enlarged_cells(cells: list[tuple[int, int, int]], fx: float,
                                                              fy: float) -> None:
    """H^p_k = sum of c^2 (a - b d^2) over the cells whose direction is within gamma = asin(r_r+s / d)
    of sector k's (VFH+ eq. 3-5), written out cell by cell."""
    c, dx, dy = window(cells, fx, fy)
    d_max = math.sqrt(2.0) * (P.cells // 2) * P.cell
    b = (P.magnitude_a - 1.0) / d_max ** 2
    expected = np.zeros(N)
    tie = np.zeros(N, bool)  # a sector's edge on a cell's gamma to rounding: either answer is right
    for i, j in {(i, j) for i, j, _ in cells}:
        x, y = float(dx[i, j]), float(dy[i, j])
        d = math.hypot(x, y)
        gamma = math.asin(min(1.0, P.enlarged / d))
        for k in range(N):
            off = abs(wrap_pi(k * P.sector - math.atan2(y, x)))
            tie[k] |= abs(off - gamma) < 1e-9
            if off <= gamma:
                expected[k] += float(c[i, j]) ** 2 * (P.magnitude_a - b * d * d)
    got = primary_histogram(c, dx, dy, P)
    assert np.allclose(got[~tie], expected[~tie], rtol=1e-9, atol=1e-6)
