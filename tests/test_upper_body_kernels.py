"""The upper-body tracker's compiled kernels (core/upper_body_kernels.py) against the numpy expressions
they replace (the tracker's code before them, kept here as the reference), on random inputs: the same
points, slices and decisions, the same values up to float rounding."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from conftest import ROOT, project_env
from core import description
from core import upper_body_kernels as kern
from core.upper_body import (
    BEHIND,
    HEAD_WIDTH,
    MAX_GAP,
    MAX_RANGE,
    MAX_SIDE,
    MIN_POINTS,
    MIN_TOP,
    NECK_RADIUS,
    PERSON_WIDTH,
    RANGE_BIN,
    SEARCH,
    SIDE_BIN,
    UpperBodyTracker,
)
from firmware_emulators.kinect import HFOV, VFOV, sense
from pybullet_world import person
from pybullet_world.raycast import Intrinsics

ROBOT = description.load()
R, T = ROBOT.kinect.rotation, ROBOT.kinect.translation
FLOOR = -float(ROBOT.linkage.mount[2])
PUBLIC = ("keep_points", "nearest_person", "take", "shoulder_top", "height_bands", "front_line",
          "shoulder_band", "head_centre")
EXAMPLES = settings(max_examples=60, deadline=None)
f32 = st.floats(-3.0, 3.0, width=32)


def numpy_keep(depth: np.ndarray, rays: np.ndarray, t: np.ndarray, floor_z: float,
               origin: tuple[int, int]) -> tuple[np.ndarray, ...]:
    w = depth.shape[1]
    flat = depth.ravel()
    z = flat.astype(np.float32) * np.float32(0.001)
    x = rays[0] * z + t[0]
    idx = np.flatnonzero((flat > 0) & (x < -BEHIND) & (x > -MAX_RANGE))
    z, x = z[idx], x[idx]
    y = rays[1, idx] * z + t[1]
    up = rays[2, idx] * z + (t[2] - np.float32(floor_z))
    keep = (np.abs(y) < MAX_SIDE) & (up > 0.25) & (up < 2.3)
    idx, x, y, up = idx[keep], x[keep], y[keep], up[keep]
    return idx % w + origin[0], idx // w + origin[1], x, y, up


def numpy_person(x: np.ndarray, y: np.ndarray, up: np.ndarray) -> np.ndarray:
    rbin = ((-x - BEHIND) / RANGE_BIN).astype(np.int64)
    counts = np.bincount(rbin)
    start = 0
    while start < counts.size:
        if counts[start] < MIN_POINTS:
            start += 1
            continue
        end = start
        while end + 1 < counts.size and counts[end + 1] >= MIN_POINTS:
            end += 1
        sel = (rbin >= max(start - 1, 0)) & (rbin <= end + 1)
        mask = numpy_lateral(y, up, sel)
        if mask is not None:
            return np.flatnonzero(mask)
        start = end + 1
    return np.empty(0, np.int64)


def numpy_lateral(y: np.ndarray, up: np.ndarray, sel: np.ndarray) -> np.ndarray | None:
    ybin = ((y + MAX_SIDE) / SIDE_BIN).astype(np.int64)
    counts = np.bincount(ybin[sel], minlength=int(2 * MAX_SIDE / SIDE_BIN) + 1)
    runs: list[tuple[int, int]] = []
    for k in np.flatnonzero(counts > 2):
        if runs and k - runs[-1][1] <= MAX_GAP + 1:
            runs[-1] = (runs[-1][0], int(k))
        else:
            runs.append((int(k), int(k)))
    centre = MAX_SIDE / SIDE_BIN
    for a, b in sorted(runs, key=lambda r: min(abs(r[0] - centre), abs(r[1] - centre))):
        if not PERSON_WIDTH[0] <= (b - a + 1) * SIDE_BIN <= PERSON_WIDTH[1]:
            continue
        mask = sel & (ybin >= a) & (ybin <= b)
        if np.count_nonzero(mask) >= MIN_POINTS and float(np.percentile(up[mask], 99)) >= MIN_TOP:
            return mask
    return None


def numpy_shoulder_top(x: np.ndarray, y: np.ndarray, up: np.ndarray, top: float) -> float:
    upper = up > top - 0.6
    ux, uy, uu = x[upper], y[upper], up[upper]
    sl = ((top - uu) / 0.02).astype(np.int64)
    n = int(sl.max()) + 1
    extent = np.zeros(n, dtype=np.float32)
    for coord in (ux, uy):
        lo = np.full(n, np.inf, dtype=np.float32)
        hi = np.full(n, -np.inf, dtype=np.float32)
        np.minimum.at(lo, sl, coord)
        np.maximum.at(hi, sl, coord)
        extent += (hi - lo) ** 2
    wide = np.flatnonzero((np.bincount(sl, minlength=n) >= 5) & (extent > HEAD_WIDTH**2))
    if not wide.size:
        return math.nan
    k = int(wide[0])
    neck = sl < k
    hx = float(np.median(ux[neck] if neck.any() else ux))
    hy = float(np.median(uy[neck] if neck.any() else uy))
    near = (sl >= k - 2) & (sl <= k) & ((ux - hx) ** 2 + (uy - hy) ** 2 > NECK_RADIUS**2)
    return float(uu[near].max()) if near.any() else top - 0.02 * k


def numpy_front_line(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    sl = ((y - y.min()) / 0.02).astype(np.int64)
    front = np.full(int(sl.max()) + 1, -np.inf, dtype=np.float32)
    np.maximum.at(front, sl, x)
    ys = y.min() + 0.02 * (np.arange(front.size) + 0.5)
    n = front.size
    mid = np.isfinite(front) & (np.arange(n) >= 0.2 * n) & (np.arange(n) <= 0.8 * n)
    if np.count_nonzero(mid) < 4:
        return math.nan, math.nan
    b, a = np.polyfit(ys[mid], front[mid], 1)
    good = mid & (np.abs(front - (a + b * ys)) < 0.03)
    if np.count_nonzero(good) >= 4:
        b, a = np.polyfit(ys[good], front[good], 1)
    return float(a), float(b)


def body_cloud(seed: int, n: int, width: float, head: float, turn: float) -> tuple[np.ndarray, ...]:
    """Points of a box-shaped upper body about 1 m behind the robot, narrower above its shoulders."""
    rng = np.random.default_rng(seed)
    up = rng.uniform(0.9, 1.75, n)
    half = np.where(up > 1.45, head, width) / 2
    y = rng.uniform(-1.0, 1.0, n) * half
    x = -1.0 + turn * y + rng.uniform(0.0, 0.12, n)
    return x.astype(np.float32), y.astype(np.float32), up.astype(np.float32)


@EXAMPLES
@given(arrays(np.uint16, st.tuples(st.integers(1, 12), st.integers(1, 40)), elements=st.integers(0, 5000)),
       st.integers(0, 320), st.integers(0, 240))
def test_keep_points_keeps_what_the_numpy_filter_keeps(depth: np.ndarray, u0: int, v0: int) -> None:
    h, w = depth.shape
    origin = (min(u0, 320 - w), min(v0, 240 - h))
    tracker = UpperBodyTracker(R, T, (HFOV, VFOV), FLOOR)
    rays = tracker.rays((320, 240), (h, w), origin)
    t = tracker.translation.astype(np.float32)
    got = kern.keep_points(depth, rays, t, FLOOR, origin, SEARCH)
    for g, want in zip(got, numpy_keep(depth, rays, t, FLOOR, origin), strict=True):
        np.testing.assert_array_equal(g, want)


@EXAMPLES
@given(st.lists(st.tuples(st.integers(0, 7), f32), max_size=120), st.booleans(), st.booleans())
def test_slice_extremes_are_bincount_and_minimum_maximum_at(pairs: list[tuple[int, float]], runs: bool,
                                                            double: bool) -> None:
    pairs = sorted(pairs, key=lambda p: p[0]) if runs else pairs  # in runs, as pixel order mostly is
    sl = np.array([p[0] for p in pairs], np.int32)
    v = np.array([p[1] for p in pairs], np.float64 if double else np.float32)
    counts, lo, hi = kern.slice_extremes(sl, v, 8)
    want_lo, want_hi = np.full(8, np.inf, np.float32), np.full(8, -np.inf, np.float32)
    np.minimum.at(want_lo, sl, v)
    np.maximum.at(want_hi, sl, v)
    np.testing.assert_array_equal(counts, np.bincount(sl, minlength=8))
    np.testing.assert_array_equal(lo, want_lo)
    np.testing.assert_array_equal(hi, want_hi)


blob = st.tuples(st.floats(0.3, 2.9), st.floats(-1.5, 1.5), st.floats(0.02, 1.6), st.floats(0.01, 0.6),
                 st.floats(0.3, 2.3), st.integers(1, 400))


@EXAMPLES
@given(st.lists(blob, min_size=1, max_size=4), st.integers(0, 2**32 - 1))
def test_nearest_person_is_the_numpy_search(blobs: list[tuple[float, ...]], seed: int) -> None:
    """Blobs of points (range, side, width, depth, top, count) in the search box, in random order."""
    rng = np.random.default_rng(seed)
    parts = []
    for near, side, width, depth, top, n in blobs:
        parts.append(np.stack([-(near + rng.uniform(0, depth, n)), side + rng.uniform(-0.5, 0.5, n) * width,
                               rng.uniform(0.25, top, n)]))
    x, y, up = rng.permutation(np.concatenate(parts, axis=1), axis=1).astype(np.float32)
    inside = (x < -BEHIND) & (x > -MAX_RANGE) & (np.abs(y) < MAX_SIDE) & (up > 0.25) & (up < 2.3)
    x, y, up = x[inside], y[inside], up[inside]
    np.testing.assert_array_equal(kern.nearest_person(x, y, up, SEARCH), numpy_person(x, y, up))


@EXAMPLES
@given(arrays(np.float32, st.integers(1, 300), elements=st.floats(0.0, 2.5, width=32)), st.floats(0.0, 100.0),
       st.integers(0, 299), st.floats(0.0, 2.5))
def test_percentile_reaches_is_numpys_percentile_against_a_level(v: np.ndarray, q: float, at: int,
                                                                 other: float) -> None:
    p = float(np.percentile(v, q))
    for level in (float(v[at % v.size]), other):  # one of the values and any
        if abs(p - level) > 1e-6:  # (numpy interpolates in float32: a rounding apart, either may be right)
            assert kern._percentile_reaches(v, q, level) == (p >= level)


def test_a_percentile_on_the_level_reaches_it() -> None:
    v = np.array([0.5] * 10 + [1.2] * 90 + [2.0] * 1, np.float32)
    for q, level in ((99.0, 1.2), (99.0, float(np.float32(1.2))), (50.0, 1.2), (5.0, 0.5)):
        assert kern._percentile_reaches(v, q, level) == (float(np.percentile(v, q)) >= level)


@EXAMPLES
@given(st.one_of(arrays(np.float32, st.integers(1, 200), elements=st.floats(-2, 2, width=32)),
                 arrays(np.float64, st.integers(1, 200), elements=st.floats(-2, 2))),
       st.floats(0.0, 100.0))
def test_median_and_percentile_are_numpys(v: np.ndarray, q: float) -> None:
    copy = v.copy()
    assert kern._median(v) == float(np.median(v))
    if v.dtype == np.float64:
        assert kern._percentile(v, q) == pytest.approx(float(np.percentile(v, q)), rel=1e-12, abs=1e-12)
    np.testing.assert_array_equal(v, copy)  # left as it was


@EXAMPLES
@given(st.lists(st.integers(0, 60), min_size=2, unique=True), st.floats(-1.5, 1.5), st.floats(-1, 1),
       st.floats(-1, 1), st.integers(0, 2**32 - 1))
def test_fit_line_is_polyfit(slices: list[int], y0: float, a: float, b: float, seed: int) -> None:
    u = y0 + 0.02 * (np.array(slices) + 0.5)  # the centres of 2 cm slices, as front_line fits them
    v = (a + b * u + np.random.default_rng(seed).normal(0, 0.01, u.size)).astype(np.float32)
    want_b, want_a = np.polyfit(u, v, 1)
    assert kern._fit_line(u, v) == pytest.approx((want_a, want_b), rel=1e-9, abs=1e-9)


@EXAMPLES
@given(arrays(np.float32, st.integers(0, 200), elements=st.floats(0.0, 2.0, width=32)),
       st.lists(st.floats(0.0, 2.0), min_size=5, max_size=5), st.integers(0, 2**32 - 1))
def test_height_bands_are_the_numpy_masks(up: np.ndarray, bounds: list[float], seed: int) -> None:
    rng = np.random.default_rng(seed)
    x, y = rng.normal(size=(2, up.size)).astype(np.float32)
    cols = rng.integers(0, 640, up.size).astype(np.int32)
    c0, c1, b0, b1, h0 = bounds
    chest, band, head = kern.height_bands(x, y, up, cols, (c0, c1), (b0, b1), h0)
    bands = ((chest, (up > c0) & (up <= c1), (x, y)), (band, (up > b0) & (up <= b1), (x, y, up, cols)),
             (head, up > h0, (x, y)))
    for got, mask, of in bands:
        for g, a in zip(got, of, strict=True):
            np.testing.assert_array_equal(g, a[mask])


@EXAMPLES
@given(arrays(np.int64, st.integers(0, 50), elements=st.integers(0, 49), unique=True))
def test_take_is_fancy_indexing(members: np.ndarray) -> None:
    members = np.sort(members)
    cols, rows = np.arange(50, dtype=np.int32), np.arange(50, 100, dtype=np.int32)
    x, y, up = (np.arange(50, dtype=np.float32) * s for s in (1, 2, 3))
    for g, a in zip(kern.take(members, cols, rows, x, y, up), (cols, rows, x, y, up), strict=True):
        np.testing.assert_array_equal(g, a[members])


@EXAMPLES
@given(st.integers(0, 2**32 - 1), st.integers(5, 3000), st.floats(0.05, 0.7), st.floats(0.05, 0.4),
       st.floats(-1.0, 1.0))
def test_shoulder_top_is_the_numpy_scan(seed: int, n: int, width: float, head: float, turn: float) -> None:
    x, y, up = body_cloud(seed, n, width, head, turn)
    top = float(up.max())
    got, want = kern.shoulder_top(x, y, up, top, HEAD_WIDTH, NECK_RADIUS), numpy_shoulder_top(x, y, up, top)
    assert got == want or (math.isnan(got) and math.isnan(want))


@EXAMPLES
@given(st.integers(0, 2**32 - 1), st.integers(1, 3000), st.floats(0.05, 0.7), st.floats(-1.0, 1.0))
def test_front_line_is_the_numpy_fit(seed: int, n: int, width: float, turn: float) -> None:
    x, y, _ = body_cloud(seed, n, width, width, turn)
    got, want = kern.front_line(x, y), numpy_front_line(x, y)
    assert np.allclose(got, want, rtol=1e-9, atol=1e-9, equal_nan=True)


@EXAMPLES
@given(st.integers(0, 2**32 - 1), st.integers(1, 2000), st.floats(-math.pi, math.pi))
def test_shoulder_band_and_head_are_numpys_medians(seed: int, n: int, angle: float) -> None:
    x, y, up = body_cloud(seed, n, 0.4, 0.2, 0.3)
    cols = np.random.default_rng(seed).integers(0, 320, n).astype(np.int32)
    top = float(up.max())
    # float64 numpy arrays, as the tracker had them (a Python float against float32 would compute in float32)
    origin, ax = np.array([-1.05, 0.0]), np.array([math.cos(angle), math.sin(angle)])
    normal = np.array([-ax[1], ax[0]])
    along = (x - origin[0]) * ax[0] + (y - origin[1]) * ax[1]
    sl = ((top - up) / 0.02).astype(np.int64)
    lo, hi = np.full(sl.max() + 1, np.inf, np.float32), np.full(sl.max() + 1, -np.inf, np.float32)
    np.minimum.at(lo, sl, along)
    np.maximum.at(hi, sl, along)
    seen = np.isfinite(lo)
    want = (cols.min(), cols.max(), float(np.median(lo[seen])), float(np.median(hi[seen])))
    assert kern.shoulder_band(x, y, up, cols, top, tuple(origin), tuple(ax)) == want
    across = (x - origin[0]) * normal[0] + (y - origin[1]) * normal[1]
    assert kern.head_centre(x, y, tuple(origin), tuple(ax), tuple(normal)) == pytest.approx(
        (float(np.median(along)), float(np.percentile(across, 5))), rel=1e-12, abs=1e-12)


def test_indices_from_bad_inputs_raise_rather_than_write_past_an_array() -> None:
    x, y, up = np.array([-1.0, -0.1], np.float32), np.zeros(2, np.float32), np.ones(2, np.float32)
    with pytest.raises(ValueError, match="outside the search box"):
        kern.nearest_person(x, y, up, SEARCH)  # 0.1 m behind the robot: nearer than BEHIND
    with pytest.raises(IndexError):
        kern.slice_extremes(np.array([0, 3], np.int32), np.zeros(2, np.float32), 3)
    rays = np.zeros((3, 3), np.float32)  # for 3 pixels, not 4
    with pytest.raises(ValueError):
        kern.keep_points(np.zeros((2, 2), np.uint16), rays, np.zeros(3, np.float32), 0.0, (0, 0), SEARCH)


def test_the_kernels_release_the_gil() -> None:
    for name in PUBLIC:
        assert getattr(kern, name).targetoptions.get("nogil"), name


WARM = """
import json, sys
import numpy as np
from core import upper_body_kernels as kern
from core.upper_body import UpperBodyTracker, load_kernels
public, frames, pose = sys.argv[1].split(","), np.load(sys.argv[2]), json.loads(sys.argv[3])
load_kernels()
loaded = {name: set(map(str, getattr(kern, name).signatures)) for name in public}
tracker = UpperBodyTracker(np.array(pose["r"]), np.array(pose["t"]), tuple(pose["fov"]), pose["floor"])
bodies = [tracker.track(frame, i) for i, frame in enumerate(frames)]
bodies.append(tracker.track(frames[0][:200, 30:290], 9, full=(320, 240), origin=(30, 0)))
bodies.append(tracker.track(np.zeros((24, 32), np.uint16), 10))
new = {name: sorted(set(map(str, getattr(kern, name).signatures)) - loaded[name]) for name in public}
print(json.dumps({"new": new, "tracked": [b.tracked for b in bodies],
                  "heads": [b.head is not None for b in bodies]}))
"""


def test_load_kernels_compiles_what_tracking_calls(tmp_path: Path) -> None:
    """In a fresh process, after load_kernels, frames that go through every kernel compile nothing more."""
    k = Intrinsics.from_fov(320, 240, math.degrees(HFOV), math.degrees(VFOV))
    seq = person.Sequence("two", [person.Pose(-1.4, 0.0, 0.0, FLOOR), person.Pose(-1.2, 0.1, 0.3, FLOOR)])
    rng = np.random.default_rng(0)
    np.save(tmp_path / "frames.npy", np.stack([sense(f.depth, rng) for f in person.render(seq, R, T, k)]))
    pose = {"r": np.asarray(R).tolist(), "t": np.asarray(T).tolist(), "fov": [HFOV, VFOV], "floor": FLOOR}
    done = subprocess.run([sys.executable, "-c", WARM, ",".join(PUBLIC), str(tmp_path / "frames.npy"),
                           json.dumps(pose)], capture_output=True, text=True, timeout=300, cwd=ROOT,
                          env=project_env())
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert out["tracked"][:3] == [True, True, True] and out["heads"][0], out
    assert out["new"] == {name: [] for name in PUBLIC}
