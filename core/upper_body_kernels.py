"""Compiled loops of the upper-body tracker: everything it does per pixel or per point (core/upper_body.py
has the algorithm, its constants, and the geometry it does once per frame).

In numpy the tracker made dozens of temporaries the size of the frame or of the user (~27k points at
320x240), and np.minimum.at/np.maximum.at and the medians were slow: 2.7 ms per 320x240 frame. These
loops make few temporaries and release the GIL, so the core's other reader threads run meanwhile.
Where numpy computed in float32 these do too, with each Python float rounded to float32 as numpy rounds
it against a float32 array, so they keep the same points, slices and decisions.
numba checks no index: the few a kernel computes from data are checked where they are made, so that a
bad input (points outside the search box, say) raises instead of writing past an array.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from core.jit import jit_nogil

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
I32 = NDArray[np.int32]
I64 = NDArray[np.int64]
SLICE = np.float32(0.02)  # m: the height (or lateral) slices the body's shape is read in


class Search(NamedTuple):
    """Where the user is looked for and what counts as a person (values and meaning: core/upper_body.py)."""

    behind: float  # m behind the robot: the search box
    max_range: float
    max_side: float
    low: float  # m above the floor
    high: float
    range_bin: float  # m: the bins
    side_bin: float
    min_points: int  # a person's shape
    min_width: float
    max_width: float
    max_gap: int
    min_top: float


@jit_nogil
def keep_points(depth: NDArray[np.uint16], rays: F32, t: F32, floor_z: float, origin: tuple[int, int],
                s: Search) -> tuple[I32, I32, F32, F32, F32]:
    """The pixels of a depth image (mm) whose base-frame point lies in the search box, in pixel order:
    their columns and rows in the full picture (the image is cut at `origin` from it), and the points' x,
    y and height above the floor. rays: (3, h*w), the base-frame direction per metre of depth.
    A row at a time: its points and tests vectorise (no branch per test), then the kept ones are copied."""
    h, w = depth.shape
    if rays.shape != (3, h * w) or t.size != 3:
        raise ValueError("rays must be (3, h*w) and t (3,)")
    cols, rows = np.empty(h * w, np.int32), np.empty(h * w, np.int32)  # int32: less to write
    x, y, up = np.empty(h * w, np.float32), np.empty(h * w, np.float32), np.empty(h * w, np.float32)
    near, far, side = np.float32(-s.behind), np.float32(-s.max_range), np.float32(s.max_side)
    low, high = np.float32(s.low), np.float32(s.high)
    dz = t[2] - np.float32(floor_z)
    rx, ry, ru = np.empty(w, np.float32), np.empty(w, np.float32), np.empty(w, np.float32)
    keep = np.empty(w, np.bool_)
    k = 0
    for r in range(h):
        for c in range(w):
            i = r * w + c
            z = np.float32(depth[r, c]) * np.float32(0.001)
            rx[c] = px = rays[0, i] * z + t[0]
            ry[c] = py = rays[1, i] * z + t[1]
            ru[c] = pu = rays[2, i] * z + dz
            inside = (px < near) & (px > far) & (abs(py) < side) & (pu > low) & (pu < high)
            keep[c] = (depth[r, c] != 0) & inside
        for c in range(w):
            if keep[c]:
                cols[k], rows[k], x[k], y[k], up[k] = c + origin[0], r + origin[1], rx[c], ry[c], ru[c]
                k += 1
    return cols[:k], rows[:k], x[:k], y[:k], up[:k]


@jit_nogil
def nearest_person(x: F32, y: F32, up: F32, s: Search) -> I64:
    """Indices of the nearest cluster that is person-sized (empty if none): contiguous occupied range bins,
    then the contiguous lateral run nearest the robot's axis. The points (inside the search box, as
    keep_points gives them) are counted once, per (range bin, side bin); only the percentile of a
    candidate's heights goes back to them."""
    if x.size == 0:
        return np.empty(0, np.int64)
    rbin, ybin, rmax, ymax = _bins(x, y, s)
    hist = _histogram(rbin, ybin, int(rmax) + 1, max(int(2 * s.max_side / s.side_bin) + 1, int(ymax) + 1))
    counts = hist.sum(axis=1)
    start = 0
    while start < counts.size:
        if counts[start] < s.min_points:
            start += 1
            continue
        end = start
        while end + 1 < counts.size and counts[end + 1] >= s.min_points:
            end += 1
        # bins with a few points next to the cluster (edges, arms) belong to it too
        lo, hi = max(start - 1, 0), end + 1
        person = _lateral_person(rbin, ybin, up, lo, hi, hist[lo:hi + 1], s)
        if person.size:
            return person
        start = end + 1
    return np.empty(0, np.int64)


@jit_nogil
def _bins(x: F32, y: F32, s: Search) -> tuple[I32, I32, np.int32, np.int32]:
    """Each point's range bin (from `behind`) and side bin (from -max_side), and the greatest of each;
    int32: the loop vectorises."""
    rbin, ybin = np.empty(x.size, np.int32), np.empty(x.size, np.int32)
    behind, range_bin = np.float32(s.behind), np.float32(s.range_bin)
    side, side_bin = np.float32(s.max_side), np.float32(s.side_bin)
    rmax = ymax = lowest = np.int32(0)
    for i in range(x.size):
        rbin[i] = np.int32((-x[i] - behind) / range_bin)
        ybin[i] = np.int32((y[i] + side) / side_bin)
        rmax, ymax, lowest = max(rmax, rbin[i]), max(ymax, ybin[i]), min(lowest, rbin[i], ybin[i])
    if lowest < 0:
        raise ValueError("points outside the search box (nearer than behind, or beyond max_side)")
    return rbin, ybin, rmax, ymax


@jit_nogil
def _histogram(rbin: I32, ybin: I32, nr: int, ny: int) -> I64:
    """The points per (range bin, side bin), a run of points in one bin at a time (see `slice_extremes`)."""
    hist = np.zeros((nr, ny), np.int64)
    r, c, run = rbin[0], ybin[0], 0
    for i in range(rbin.size):
        if rbin[i] != r or ybin[i] != c:
            hist[r, c] += run
            r, c, run = rbin[i], ybin[i], 0
        run += 1
    hist[r, c] += run
    return hist


@jit_nogil
def _lateral_person(rbin: I32, ybin: I32, up: F32, lo: int, hi: int, hist: I64, s: Search) -> I64:
    """Of the points in range bins lo..hi (hist: their counts per range and side bin), those of the
    nearest-to-the-axis lateral run that is a person."""
    counts = hist.sum(axis=0)
    starts, ends = np.empty(counts.size, np.int64), np.empty(counts.size, np.int64)
    runs = 0
    for k in range(counts.size):
        if counts[k] <= 2:
            continue
        if runs and k - ends[runs - 1] <= s.max_gap + 1:
            ends[runs - 1] = k
        else:
            starts[runs], ends[runs] = k, k
            runs += 1
    centre = s.max_side / s.side_bin
    off = np.minimum(np.abs(starts[:runs] - centre), np.abs(ends[:runs] - centre))
    for j in np.argsort(off, kind="mergesort"):  # stable: ties in the order of the runs
        a, b = starts[j], ends[j]
        width = (b - a + 1) * s.side_bin
        n = counts[a:b + 1].sum()
        if not s.min_width <= width <= s.max_width or n < s.min_points:
            continue
        everyone = n == rbin.size  # the usual frame: the box holds every point
        members = np.arange(n) if everyone else _in_box(rbin, ybin, lo, hi, a, b)
        if _percentile_reaches(up if everyone else up[members], 99.0, s.min_top):
            return members
    return np.empty(0, np.int64)


@jit_nogil
def _in_box(rbin: I32, ybin: I32, r0: int, r1: int, y0: int, y1: int) -> I64:
    """Indices of the points in range bins r0..r1 and side bins y0..y1."""
    out = np.empty(rbin.size, np.int64)
    n = 0
    for i in range(rbin.size):
        if (r0 <= rbin[i]) & (rbin[i] <= r1) & (y0 <= ybin[i]) & (ybin[i] <= y1):  # one branch, not four
            out[n] = i
            n += 1
    return out[:n]


@jit_nogil
def _percentile_reaches(v: F32, q: float, level: float) -> bool:
    """np.percentile(v, q) >= level (linear interpolation), by counting: no copy, no sort. The percentile
    lies between the i-th and (i+1)-th smallest values, and the count of values under level places it."""
    rank = (v.size - 1) * q / 100.0
    i = math.floor(rank)
    below = 0
    for u in v:
        below += u < level  # no branch: vectorises
    if below != i + 1:
        return below <= i
    a, b = -np.inf, np.inf  # level is between them: the greatest value under it, the least of the others
    for u in v:
        if u < level:
            a = max(a, u)
        else:
            b = min(b, u)
    return a + (rank - i) * (b - a) >= level


@jit_nogil
def take(members: I64, cols: I32, rows: I32, x: F32, y: F32,
         up: F32) -> tuple[I32, I32, F32, F32, F32]:
    """The points at `members` (ascending) of each array: the arrays themselves when that is all of them
    (the usual frame, with nobody else in the search box)."""
    if members.size == x.size:
        return cols, rows, x, y, up
    return cols[members], rows[members], x[members], y[members], up[members]


@jit_nogil
def _slices(v: F32, start: float, down: bool) -> I32:
    """Each value's 2 cm slice from `start`, downwards or upwards (in float32, as numpy had it)."""
    start32 = np.float32(start)
    sl = np.empty(v.size, np.int32)
    for i in range(v.size):
        sl[i] = np.int32((start32 - v[i] if down else v[i] - start32) / SLICE)
    return sl


@jit_nogil
def slice_extremes(sl: NDArray[np.integer], v: NDArray[np.floating], n: int) -> tuple[I64, F32, F32]:
    """Of each slice 0..n-1 (sl: each value's slice): the count of its values, the least and the greatest
    as float32 (inf and -inf when it has none): np.bincount, np.minimum.at and np.maximum.at. A run of
    values in one slice is reduced at once: consecutive points (pixel order) mostly share a slice, and a
    store per point would wait on the previous one's."""
    counts = np.zeros(n, np.int64)
    lo = np.full(n, np.inf, np.float32)
    hi = np.full(n, -np.inf, np.float32)
    if sl.size == 0:
        return counts, lo, hi
    k, run, a, b = sl[0], 0, v[0], v[0]
    for i in range(sl.size):
        if sl[i] != k or i == 0:
            if not 0 <= sl[i] < n:
                raise IndexError("a slice outside 0..n-1")
            counts[k], lo[k], hi[k] = counts[k] + run, min(lo[k], a), max(hi[k], b)
            k, run, a, b = sl[i], 0, v[i], v[i]
        run, a, b = run + 1, min(a, v[i]), max(b, v[i])
    counts[k], lo[k], hi[k] = counts[k] + run, min(lo[k], a), max(hi[k], b)
    return counts, lo, hi


@jit_nogil
def _nth(a: NDArray[np.floating], k: int) -> None:
    """Reorders a so that a[k] is its k-th smallest value, a[:k] <= a[k] <= a[k + 1:]: Hoare's quickselect
    (numba's np.partition, with its copies and NaN tests, was 2-3 times slower)."""
    lo, hi = 0, a.size - 1
    while lo < hi:
        mid = (lo + hi) // 2  # the median of three as the pivot
        if a[mid] < a[lo]:
            a[lo], a[mid] = a[mid], a[lo]
        if a[hi] < a[lo]:
            a[lo], a[hi] = a[hi], a[lo]
        if a[hi] < a[mid]:
            a[mid], a[hi] = a[hi], a[mid]
        pivot = a[mid]
        i, j = lo, hi
        while i <= j:
            while a[i] < pivot:
                i += 1
            while pivot < a[j]:
                j -= 1
            if i <= j:
                a[i], a[j] = a[j], a[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            break


@jit_nogil
def _median(v: NDArray[np.floating]) -> float:
    """np.median: the middle value, or the mean of the middle two in v's own precision."""
    a = v.copy()
    h = a.size // 2
    _nth(a, h)
    if a.size % 2:
        return float(a[h])
    return float((a[:h].max() + a[h]) / 2)


@jit_nogil
def _percentile(v: F64, q: float) -> float:
    """np.percentile(v, q) (linear interpolation), computed as numpy does."""
    a = v.copy()
    quantile = q / 100
    rank = a.size * quantile + (1 - quantile) - 1
    k = min(max(math.floor(rank), 0), a.size - 1)
    _nth(a, k)
    lo = float(a[k])
    hi = float(a[k + 1:].min()) if k + 1 < a.size else lo
    t = rank - k
    return lo + (hi - lo) * t if t < 0.5 else hi - (hi - lo) * (1 - t)


@jit_nogil
def shoulder_top(x: F32, y: F32, up: F32, top: float, head_width: float, neck_radius: float) -> float:
    """Height of the shoulders' top: scanning down from `top` in 2 cm slices, the first slice wider than a
    head, refined to its highest point away from the neck's axis. NaN if no slice is that wide."""
    ux, uy, uu, sl = _upper(x, y, up, top)
    n = sl.max() + 1
    counts, lox, hix = slice_extremes(sl, ux, n)
    loy, hiy = slice_extremes(sl, uy, n)[1:]
    k = 0  # the first slice wider than a head (its top view's diagonal: so a turned user's shoulders count)
    while k < n:
        dx, dy = hix[k] - lox[k], hiy[k] - loy[k]
        if counts[k] >= 5 and dx * dx + dy * dy > np.float32(head_width**2):
            break
        k += 1
    if k == n:
        return np.nan
    hx, hy = _neck_axis(ux, uy, sl, k)
    r2 = np.float32(neck_radius**2)
    highest = -np.inf
    for j in range(sl.size):
        ex, ey = ux[j] - hx, uy[j] - hy
        if k - 2 <= sl[j] <= k and ex * ex + ey * ey > r2:
            highest = max(highest, uu[j])
    return highest if highest > -np.inf else top - 0.02 * k


@jit_nogil
def _upper(x: F32, y: F32, up: F32, top: float) -> tuple[F32, F32, F32, I32]:
    """The points within 0.6 m of `top` (where the shoulders are), with their 2 cm slices down from it,
    in float32 as numpy had them."""
    level, top32 = np.float32(top - 0.6), np.float32(top)
    ox, oy, ou = np.empty(x.size, np.float32), np.empty(x.size, np.float32), np.empty(x.size, np.float32)
    sl = np.empty(x.size, np.int32)
    n = 0
    for i in range(x.size):
        if up[i] > level:
            ox[n], oy[n], ou[n], sl[n] = x[i], y[i], up[i], np.int32((top32 - up[i]) / SLICE)
            n += 1
    return ox[:n], oy[:n], ou[:n], sl[:n]


@jit_nogil
def _neck_axis(x: F32, y: F32, sl: I32, k: int) -> tuple[np.float32, np.float32]:
    """The median x and y of the points in the slices above slice k (of all of them if there are none)."""
    nx, ny = np.empty(x.size, np.float32), np.empty(x.size, np.float32)
    n = 0
    for i in range(x.size):
        if sl[i] < k:
            nx[n], ny[n] = x[i], y[i]
            n += 1
    if n == 0:
        return np.float32(_median(x)), np.float32(_median(y))
    return np.float32(_median(nx[:n])), np.float32(_median(ny[:n]))


@jit_nogil
def height_bands(x: F32, y: F32, up: F32, cols: I32, chest: tuple[float, float], band: tuple[float, float],
                 head: float) -> tuple[tuple[F32, F32], tuple[F32, F32, F32, I32], tuple[F32, F32]]:
    """In one pass, the points the joints are read from: the chest's (x, y) with up in (chest[0],
    chest[1]], the shoulder band's (x, y, up, column) with up in (band[0], band[1]], the head's (x, y) with
    up above `head`; the bounds rounded to float32, as numpy compared them."""
    c0, c1, b0, b1 = np.float32(chest[0]), np.float32(chest[1]), np.float32(band[0]), np.float32(band[1])
    h0, n = np.float32(head), x.size
    cx, cy = np.empty(n, np.float32), np.empty(n, np.float32)
    bx, by = np.empty(n, np.float32), np.empty(n, np.float32)
    bu, bc = np.empty(n, np.float32), np.empty(n, np.int32)
    hx, hy = np.empty(n, np.float32), np.empty(n, np.float32)
    nc = nb = nh = 0
    for i in range(x.size):
        u = up[i]
        if c0 < u <= c1:
            cx[nc], cy[nc] = x[i], y[i]
            nc += 1
        if b0 < u <= b1:
            bx[nb], by[nb], bu[nb], bc[nb] = x[i], y[i], u, cols[i]
            nb += 1
        if u > h0:
            hx[nh], hy[nh] = x[i], y[i]
            nh += 1
    return (cx[:nc], cy[:nc]), (bx[:nb], by[:nb], bu[:nb], bc[:nb]), (hx[:nh], hy[:nh])


@jit_nogil
def front_line(x: F32, y: F32) -> tuple[float, float]:
    """(a, b) of the line x = a + b y through the front-most point of each 2 cm lateral slice of the middle
    60% of the chest (x, y); slices far off the first fit (an arm held in front) are left out of the
    second. NaN when there are fewer than 4 such slices (or no points)."""
    if x.size == 0:
        return np.nan, np.nan
    y0 = y.min()
    sl = _slices(y, y0, False)
    front = slice_extremes(sl, x, sl.max() + 1)[2]
    n = front.size
    ys = y0 + 0.02 * (np.arange(n) + 0.5)
    k = np.arange(n)
    mid = np.isfinite(front) & (k >= 0.2 * n) & (k <= 0.8 * n)
    if np.count_nonzero(mid) < 4:
        return np.nan, np.nan
    a, b = _fit_line(ys[mid], front[mid])
    good = mid & (np.abs(front - (a + b * ys)) < 0.03)
    if np.count_nonzero(good) >= 4:
        a, b = _fit_line(ys[good], front[good])
    return a, b


@jit_nogil
def _fit_line(u: F64, v: F32) -> tuple[float, float]:
    """Least squares (a, b) of v = a + b u: np.polyfit(u, v, 1) reversed, in closed form."""
    um, vm = u.mean(), v.astype(np.float64).mean()
    b = np.sum((u - um) * (v - vm)) / np.sum((u - um) ** 2)
    return vm - b * um, b


@jit_nogil
def shoulder_band(x: F32, y: F32, up: F32, cols: I32, top: float, origin: tuple[float, float],
                  ax: tuple[float, float]) -> tuple[int, int, float, float]:
    """Of the band under the shoulder tops (not empty): its first and last column, and its ends along the
    shoulder axis `ax` from `origin`: the median over its 2 cm height slices (down from `top`) of each
    slice's ends (robust to how densely an end is seen)."""
    along = (x - origin[0]) * ax[0] + (y - origin[1]) * ax[1]
    sl = _slices(up, top, True)
    lo, hi = slice_extremes(sl, along, sl.max() + 1)[1:]
    seen = np.isfinite(lo)
    return cols.min(), cols.max(), _median(lo[seen]), _median(hi[seen])


@jit_nogil
def head_centre(x: F32, y: F32, origin: tuple[float, float], ax: tuple[float, float],
                normal: tuple[float, float]) -> tuple[float, float]:
    """Of the head's points (not none): their median along `ax` and their 5th percentile along `normal`
    (the head's front), from `origin`."""
    dx, dy = x - origin[0], y - origin[1]
    return _median(dx * ax[0] + dy * ax[1]), _percentile(dx * normal[0] + dy * normal[1], 5.0)
