"""Analytic ray casting against the world's primitives, compiled with numba.

pybullet's TinyRenderer and rayTestBatch cost 11-41 ms per depth frame and 2-6 ms per laser scan on this
machine (shared reference measurements); exact intersection with the few primitives of the lab is 10-50x
cheaper. The world keeps a Scene in sync with its bodies and renders laser ranges and depth from it.
Kernels are single-threaded on purpose: with the core and the emulators busy on a 2-core machine,
numba's parallel loops (OpenMP) were measured 10-70x slower than serial ones (bench/bench_raycast.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

F64 = NDArray[np.float64]

# Primitive kinds and their packed parameters (one row of 15 floats each):
PLANE = 0  # point(3), unit normal(3)
SPHERE = 1  # centre(3), radius
CAPSULE = 2  # end a(3), end b(3), radius
CYLINDER = 3  # end a(3), end b(3), radius (capped)
BOX = 4  # centre(3), half extents(3), rotation box->scene (9, row-major)
_WIDTH = 15
_EPS = 1e-9
# fast-math without the no-inf/no-nan assumptions: misses are inf by design
_FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole model of a depth camera. Pixel (u, v) looks along ((u - cx)/fx, (v - cy)/fy, 1) in the
    optical frame (x right, y down, z forward) — OpenNI's convert_depth_to_world convention (no half
    pixel), so world points computed by OpenNI and by this renderer agree."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float, vfov_deg: float) -> Intrinsics:
        fx = width / (2.0 * math.tan(math.radians(hfov_deg) / 2.0))
        fy = height / (2.0 * math.tan(math.radians(vfov_deg) / 2.0))
        return cls(width, height, fx, fy, width / 2.0, height / 2.0)

    @classmethod
    def kinect_v1(cls, width: int = 320, height: int = 240) -> Intrinsics:
        return cls.from_fov(width, height, 58.5, 45.6)


class Scene:
    """Primitives in one frame. `add_*` returns a handle; `set_*` moves a primitive (for moving bodies)."""

    def __init__(self) -> None:
        self._rows = np.zeros((0, _WIDTH))
        self._kinds = np.zeros(0, dtype=np.int64)
        self._bounds = np.zeros((0, 6))  # axis-aligned bounds (lo, hi) of each primitive; infinite for planes

    def __len__(self) -> int:
        return len(self._kinds)

    def _add(self, kind: int, row: F64) -> int:
        self._rows = np.vstack([self._rows, row[None, :]])
        self._kinds = np.append(self._kinds, kind)
        self._bounds = np.vstack([self._bounds, _aabb(kind, row)[None, :]])
        return len(self._kinds) - 1

    def _set(self, handle: int, kind: int, row: F64) -> None:
        if self._kinds[handle] != kind:
            raise ValueError(f"primitive {handle} is not of the kind being set")
        self._rows[handle] = row
        self._bounds[handle] = _aabb(kind, row)

    @staticmethod
    def _plane_row(point: ArrayLike, normal: ArrayLike) -> F64:
        n = np.asarray(normal, float)
        norm = np.linalg.norm(n)
        if norm == 0:
            raise ValueError("a plane's normal must not be zero")
        return np.concatenate([np.asarray(point, float), n / norm, np.zeros(9)])

    @staticmethod
    def _sphere_row(centre: ArrayLike, radius: float) -> F64:
        return np.concatenate([np.asarray(centre, float), [_positive(radius)], np.zeros(11)])

    @staticmethod
    def _segment_row(a: ArrayLike, b: ArrayLike, radius: float) -> F64:
        return np.concatenate([np.asarray(a, float), np.asarray(b, float), [_positive(radius)], np.zeros(8)])

    @staticmethod
    def _box_row(centre: ArrayLike, half_extents: ArrayLike, rotation: ArrayLike | None) -> F64:
        r = np.eye(3) if rotation is None else np.asarray(rotation, float)
        h = np.asarray(half_extents, float)
        if np.any(h <= 0):
            raise ValueError("a box's half extents must be positive")
        return np.concatenate([np.asarray(centre, float), h, r.reshape(9)])

    def add_plane(self, point: ArrayLike, normal: ArrayLike) -> int:
        return self._add(PLANE, self._plane_row(point, normal))

    def add_sphere(self, centre: ArrayLike, radius: float) -> int:
        return self._add(SPHERE, self._sphere_row(centre, radius))

    def add_capsule(self, a: ArrayLike, b: ArrayLike, radius: float) -> int:
        return self._add(CAPSULE, self._segment_row(a, b, radius))

    def add_cylinder(self, a: ArrayLike, b: ArrayLike, radius: float) -> int:
        return self._add(CYLINDER, self._segment_row(a, b, radius))

    def add_box(self, centre: ArrayLike, half_extents: ArrayLike, rotation: ArrayLike | None = None) -> int:
        return self._add(BOX, self._box_row(centre, half_extents, rotation))

    def set_sphere(self, handle: int, centre: ArrayLike, radius: float) -> None:
        self._set(handle, SPHERE, self._sphere_row(centre, radius))

    def set_capsule(self, handle: int, a: ArrayLike, b: ArrayLike, radius: float) -> None:
        self._set(handle, CAPSULE, self._segment_row(a, b, radius))

    def set_cylinder(self, handle: int, a: ArrayLike, b: ArrayLike, radius: float) -> None:
        self._set(handle, CYLINDER, self._segment_row(a, b, radius))

    def set_box(self, handle: int, centre: ArrayLike, half_extents: ArrayLike,
                rotation: ArrayLike | None = None) -> None:
        self._set(handle, BOX, self._box_row(centre, half_extents, rotation))

    def cast(self, origins: ArrayLike, directions: ArrayLike, max_range: float = math.inf,
             only: NDArray[np.bool_] | None = None) -> F64:
        """Distance along each ray to the first hit (in units of |direction|), inf where nothing is hit
        within max_range. origins: (3,) or (N, 3); directions: (N, 3). `only`: a mask of the primitives
        that can be hit at all (a caller's culling, e.g. those crossing a scanner's plane)."""
        d = np.ascontiguousarray(np.asarray(directions, float).reshape(-1, 3))
        o = np.ascontiguousarray(np.broadcast_to(np.asarray(origins, float), d.shape))
        out = np.empty(len(d))
        if only is None:
            _cast(o, d, self._kinds, self._rows, self._bounds, float(max_range), out)
        else:
            _cast(o, d, self._kinds[only], self._rows[only], self._bounds[only], float(max_range), out)
        return out

    def crossing(self, point: ArrayLike, normal: ArrayLike) -> NDArray[np.bool_]:
        """Mask of the primitives whose bounds meet the plane through `point` with `normal`."""
        # planes (infinite bounds) meet almost any plane
        finite = np.asarray(np.isfinite(self._bounds).all(axis=1, keepdims=True))
        lo, hi = self._bounds[:, :3], self._bounds[:, 3:]
        centre = np.where(finite, (lo + hi) / 2, 0.0)
        half = np.where(finite, (hi - lo) / 2, 0.0)
        n = np.asarray(normal, float)
        distance = np.abs((centre - np.asarray(point, float)) @ n)
        return np.asarray(~finite[:, 0] | (distance <= half @ np.abs(n)), dtype=np.bool_)

    def hit_ids(self, origins: ArrayLike, directions: ArrayLike,
                max_range: float = math.inf) -> NDArray[np.int64]:
        """Handle of the primitive each ray hits first, -1 for none (for masks and tests)."""
        d = np.ascontiguousarray(np.asarray(directions, float).reshape(-1, 3))
        o = np.ascontiguousarray(np.broadcast_to(np.asarray(origins, float), d.shape))
        dist = np.empty(len(d))
        ids = np.empty(len(d), dtype=np.int64)
        _cast_ids(o, d, self._kinds, self._rows, self._bounds, float(max_range), dist, ids)
        return ids

    def depth_image(self, rotation: ArrayLike, translation: ArrayLike, k: Intrinsics,
                    max_range: float = math.inf) -> F64:
        """True depth (metres along the optical axis) of each pixel, inf where nothing is hit.
        rotation/translation: the optical frame in the scene frame, p_scene = R p_cam + t."""
        out = np.full((k.height, k.width), math.inf if max_range == math.inf else float(max_range))
        _depth(np.ascontiguousarray(np.asarray(rotation, float)), np.asarray(translation, float),
               k.fx, k.fy, k.cx, k.cy, self._kinds, self._rows, self._bounds, out)
        out[out >= max_range] = math.inf
        return out


def _aabb(kind: int, p: F64) -> F64:
    if kind == PLANE:
        return np.array([-math.inf] * 3 + [math.inf] * 3)
    if kind == SPHERE:
        return np.concatenate([p[:3] - p[3], p[:3] + p[3]])
    if kind == BOX:
        reach = np.abs(p[6:15].reshape(3, 3)) @ p[3:6]
        return np.concatenate([p[:3] - reach, p[:3] + reach])
    a, b, r = p[0:3], p[3:6], p[6]
    if kind == CAPSULE:
        reach = np.full(3, r)
    else:  # a capped cylinder's discs reach r * sqrt(1 - axis_i^2) along each axis
        axis = (b - a) / max(float(np.linalg.norm(b - a)), 1e-300)
        reach = r * np.sqrt(np.clip(1.0 - axis * axis, 0.0, 1.0))
    return np.concatenate([np.minimum(a, b) - reach, np.maximum(a, b) + reach])


def _positive(radius: float) -> float:
    if not radius > 0:
        raise ValueError("a radius must be positive")
    return float(radius)


def planar_directions(angles: ArrayLike, rotation: ArrayLike | None = None) -> F64:
    """Unit ray directions of a scanner at the given bearings (rad, counter-clockwise from its x axis in
    its x-y plane), turned into the scene frame by `rotation` (scanner -> scene)."""
    a = np.asarray(angles, float)
    d = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
    return d if rotation is None else d @ np.asarray(rotation, float).T


@numba.njit(cache=True, fastmath=_FAST)
def _hit(kind: int, p: F64, ox: float, oy: float, oz: float, dx: float, dy: float, dz: float) -> float:
    """Smallest t > eps with o + t d on the primitive's surface, or inf."""
    inf = math.inf
    if kind == PLANE:
        den = dx * p[3] + dy * p[4] + dz * p[5]
        if abs(den) < 1e-15:
            return inf
        t = ((p[0] - ox) * p[3] + (p[1] - oy) * p[4] + (p[2] - oz) * p[5]) / den
        return t if t > _EPS else inf
    if kind == SPHERE:
        return _sphere(ox - p[0], oy - p[1], oz - p[2], dx, dy, dz, p[3])
    if kind in (CAPSULE, CYLINDER):
        bax, bay, baz = p[3] - p[0], p[4] - p[1], p[5] - p[2]
        oax, oay, oaz = ox - p[0], oy - p[1], oz - p[2]
        r = p[6]
        baba = bax * bax + bay * bay + baz * baz
        bard = bax * dx + bay * dy + baz * dz
        baoa = bax * oax + bay * oay + baz * oaz
        rdoa = dx * oax + dy * oay + dz * oaz
        oaoa = oax * oax + oay * oay + oaz * oaz
        dd = dx * dx + dy * dy + dz * dz
        # lateral surface: |(oa + t d) x ba|^2 = r^2 |ba|^2, written as a t^2 + 2 b t + c = 0
        a = baba * dd - bard * bard
        b = baba * rdoa - baoa * bard
        c = baba * oaoa - baoa * baoa - r * r * baba
        best = inf
        if a > 1e-15:
            h = b * b - a * c
            if h >= 0.0:
                sq = math.sqrt(h)
                for t in ((-b - sq) / a, (-b + sq) / a):
                    if t > _EPS:
                        y = baoa + t * bard
                        if -1e-12 * baba <= y <= baba * (1.0 + 1e-12):  # watertight at the rims
                            best = min(best, t)
        if kind == CAPSULE:
            best = min(best, _sphere(oax, oay, oaz, dx, dy, dz, r))
            best = min(best, _sphere(ox - p[3], oy - p[4], oz - p[5], dx, dy, dz, r))
            return best
        # caps: discs of radius r at both ends, normal along ba
        if abs(bard) > 1e-15:
            for cx, cy, cz in ((p[0], p[1], p[2]), (p[3], p[4], p[5])):
                t = (bax * (cx - ox) + bay * (cy - oy) + baz * (cz - oz)) / bard
                if _EPS < t < best:
                    qx, qy, qz = ox + t * dx - cx, oy + t * dy - cy, oz + t * dz - cz
                    if qx * qx + qy * qy + qz * qz <= r * r * (1.0 + 1e-9):
                        best = t
        return best
    # BOX: slabs in the box frame (rotation stored box -> scene, so scene -> box is its transpose)
    rx, ry, rz = ox - p[0], oy - p[1], oz - p[2]
    lo = -inf
    hi = inf
    for i in range(3):
        ax, ay, az = p[6 + i], p[9 + i], p[12 + i]  # column i of R: box axis i in the scene
        oo = rx * ax + ry * ay + rz * az
        dl = dx * ax + dy * ay + dz * az
        h = p[3 + i]
        if abs(dl) < 1e-15:
            if oo < -h or oo > h:
                return inf
        else:
            t1 = (-h - oo) / dl
            t2 = (h - oo) / dl
            if t1 > t2:
                t1, t2 = t2, t1
            lo = max(lo, t1)
            hi = min(hi, t2)
            if lo > hi + 1e-12 * (1.0 + abs(hi)):  # tolerant, so edges are watertight
                return inf
    if lo > _EPS:
        return lo
    if hi > _EPS:
        return hi  # origin inside the box
    return inf


@numba.njit(cache=True, fastmath=_FAST)
def _sphere(ocx: float, ocy: float, ocz: float, dx: float, dy: float, dz: float, r: float) -> float:
    a = dx * dx + dy * dy + dz * dz
    b = ocx * dx + ocy * dy + ocz * dz
    c = ocx * ocx + ocy * ocy + ocz * ocz - r * r
    h = b * b - a * c
    if h < 0.0 or a == 0.0:
        return math.inf
    sq = math.sqrt(h)
    t = (-b - sq) / a
    if t > _EPS:
        return t
    t = (-b + sq) / a
    return t if t > _EPS else math.inf


@numba.njit(cache=True)
def _may_hit(b: F64, ox: float, oy: float, oz: float, dx: float, dy: float, dz: float, best: float) -> bool:
    """Cheap reject: does the ray enter the bounds b = (lo, hi) before `best`?"""
    lo = 0.0
    hi = best
    for i, o, d in ((0, ox, dx), (1, oy, dy), (2, oz, dz)):
        if b[i] == -math.inf and b[i + 3] == math.inf:
            continue
        if abs(d) < 1e-15:
            if o < b[i] or o > b[i + 3]:
                return False
            continue
        t1 = (b[i] - o) / d
        t2 = (b[i + 3] - o) / d
        if t1 > t2:
            t1, t2 = t2, t1
        lo = max(lo, t1)
        hi = min(hi, t2)
        if lo > hi + 1e-12 * (1.0 + abs(hi)):
            return False
    return True


@numba.njit(cache=True)
def _first(kinds: NDArray[np.int64], rows: F64, bounds: F64, ox: float, oy: float, oz: float,
           dx: float, dy: float, dz: float, max_t: float) -> tuple[float, int]:
    best = max_t
    which = -1
    for j in range(len(kinds)):
        if not _may_hit(bounds[j], ox, oy, oz, dx, dy, dz, best):
            continue
        t = _hit(kinds[j], rows[j], ox, oy, oz, dx, dy, dz)
        if t < best:
            best = t
            which = j
    return (best, which) if which >= 0 else (math.inf, -1)


@numba.njit(cache=True)
def _cast(o: F64, d: F64, kinds: NDArray[np.int64], rows: F64, bounds: F64, max_t: float, out: F64) -> None:
    for i in range(len(d)):
        out[i] = _first(kinds, rows, bounds, o[i, 0], o[i, 1], o[i, 2], d[i, 0], d[i, 1], d[i, 2], max_t)[0]


@numba.njit(cache=True)
def _cast_ids(o: F64, d: F64, kinds: NDArray[np.int64], rows: F64, bounds: F64, max_t: float, out: F64,
              ids: NDArray[np.int64]) -> None:
    for i in range(len(d)):
        out[i], ids[i] = _first(kinds, rows, bounds, o[i, 0], o[i, 1], o[i, 2], d[i, 0], d[i, 1], d[i, 2],
                                max_t)


@numba.njit(cache=True)
def _hull_points(kind: int, p: F64, b: F64) -> F64:
    """Points whose convex hull holds the primitive: a box's own 8 corners, the 8 corners of the cubes
    round a segment's two ends, else the 8 corners of its bounds (tighter than the bounds for anything
    turned or slanted)."""
    if kind == BOX:
        pts = np.empty((8, 3))
        for c in range(8):
            hx = p[3] if c & 1 else -p[3]
            hy = p[4] if c & 2 else -p[4]
            hz = p[5] if c & 4 else -p[5]
            for i in range(3):
                pts[c, i] = p[i] + p[6 + 3 * i] * hx + p[7 + 3 * i] * hy + p[8 + 3 * i] * hz
        return pts
    if CAPSULE <= kind <= CYLINDER:  # the two segment kinds
        pts = np.empty((16, 3))
        for e in range(2):
            for c in range(8):
                pts[8 * e + c, 0] = p[3 * e] + (p[6] if c & 1 else -p[6])
                pts[8 * e + c, 1] = p[3 * e + 1] + (p[6] if c & 2 else -p[6])
                pts[8 * e + c, 2] = p[3 * e + 2] + (p[6] if c & 4 else -p[6])
        return pts
    pts = np.empty((8, 3))
    for c in range(8):
        pts[c, 0] = b[3] if c & 1 else b[0]
        pts[c, 1] = b[4] if c & 2 else b[1]
        pts[c, 2] = b[5] if c & 4 else b[2]
    return pts


@numba.njit(cache=True)
def _pixel_window(kind: int, p: F64, b: F64, r: F64, t: F64, fx: float, fy: float, cx: float, cy: float,
                  width: int, height: int) -> tuple[int, int, int, int]:
    """A conservative pixel rectangle [u0, u1) x [v0, v1) covering the projection of the primitive."""
    if b[0] == -math.inf:
        return 0, width, 0, height
    pts = _hull_points(kind, p, b)
    n = len(pts)
    xlo = ylo = math.inf
    xhi = yhi = -math.inf
    behind = 0
    # The view frustum's side planes (x = x0 z, x = x1 z, y = y0 z, y = y1 z): a hull wholly outside one
    # of them is not seen, even when it straddles the image plane (a mast just below the camera).
    x0, x1 = (-0.5 - cx) / fx, (width - 0.5 - cx) / fx
    y0, y1 = (-0.5 - cy) / fy, (height - 0.5 - cy) / fy
    left = right = top = bottom = 0
    for c in range(n):
        px = pts[c, 0] - t[0]
        py = pts[c, 1] - t[1]
        pz = pts[c, 2] - t[2]
        # point in the optical frame: R^T (p - t)
        z = r[0, 2] * px + r[1, 2] * py + r[2, 2] * pz
        xz = r[0, 0] * px + r[1, 0] * py + r[2, 0] * pz
        yz = r[0, 1] * px + r[1, 1] * py + r[2, 1] * pz
        left += xz < x0 * z
        right += xz > x1 * z
        top += yz < y0 * z
        bottom += yz > y1 * z
        if z <= 1e-6:
            behind += 1
            continue
        x, y = xz / z, yz / z
        xlo, xhi, ylo, yhi = min(xlo, x), max(xhi, x), min(ylo, y), max(yhi, y)
    if behind == n or left == n or right == n or top == n or bottom == n:
        return 0, 0, 0, 0
    if behind:
        return 0, width, 0, height  # straddles the image plane: no finite bound (safe)
    u0 = max(0, math.floor(cx + fx * xlo))
    u1 = min(width, math.ceil(cx + fx * xhi) + 1)
    v0 = max(0, math.floor(cy + fy * ylo))
    v1 = min(height, math.ceil(cy + fy * yhi) + 1)
    return u0, max(u0, u1), v0, max(v0, v1)


@numba.njit(cache=True, fastmath=_FAST)
def _depth(r: F64, t: F64, fx: float, fy: float, cx: float, cy: float, kinds: NDArray[np.int64], rows: F64,
           bounds: F64, out: F64) -> None:
    """Z-buffer over primitives: each is intersected only with the pixels its bounds project onto.
    The optical direction (x, y, 1) makes the ray parameter the z-depth itself."""
    height, width = out.shape
    for j in range(len(kinds)):
        kind = kinds[j]
        p = rows[j]
        u0, u1, v0, v1 = _pixel_window(kind, p, bounds[j], r, t, fx, fy, cx, cy, width, height)
        if kind == BOX:
            _box_pixels(r, t, fx, fy, cx, cy, p, u0, u1, v0, v1, out)
            continue
        if kind == SPHERE:
            _sphere_pixels(r, t, fx, fy, cx, cy, p, u0, u1, v0, v1, out)
            continue
        if CAPSULE <= kind <= CYLINDER:
            _segment_pixels(kind, r, t, fx, fy, cx, cy, p, u0, u1, v0, v1, out)
            continue
        for v in range(v0, v1):
            y = (v - cy) / fy
            for u in range(u0, u1):
                dx, dy, dz = _pixel_ray(r, (u - cx) / fx, y)
                hit = _hit(kind, p, t[0], t[1], t[2], dx, dy, dz)
                if hit < out[v, u]:
                    out[v, u] = hit


@numba.njit(cache=True, fastmath=_FAST, inline="always")
def _pixel_ray(r: F64, x: float, y: float) -> tuple[float, float, float]:
    """The scene direction of the optical ray (x, y, 1)."""
    return (r[0, 0] * x + r[0, 1] * y + r[0, 2], r[1, 0] * x + r[1, 1] * y + r[1, 2],
            r[2, 0] * x + r[2, 1] * y + r[2, 2])


# numpy's error model: division by zero gives inf (no check and branch per division, which would keep
# the pixel loop scalar); a ray parallel to a slab is handled by the select on |d| < 1e-15
@numba.njit(cache=True, fastmath=_FAST, error_model="numpy")
def _box_pixels(r: F64, t: F64, fx: float, fy: float, cx: float, cy: float, p: F64, u0: int, u1: int,
                v0: int, v1: int, out: F64) -> None:
    """_hit's slab test for one box over a pixel window, with what does not depend on the pixel taken
    out of the loop (the room and the user's boxes are most of a frame's tests), and the pixel loop
    written without branches (selects, min/max) over a row slice, so that it compiles to SIMD code."""
    a = np.empty(3)  # box axis i . pixel direction = a_i x + b_i y + c_i
    b = np.empty(3)
    c = np.empty(3)
    oo = np.empty(3)  # the camera on box axis i
    for i in range(3):
        ax, ay, az = p[6 + i], p[9 + i], p[12 + i]
        a[i] = r[0, 0] * ax + r[1, 0] * ay + r[2, 0] * az
        b[i] = r[0, 1] * ax + r[1, 1] * ay + r[2, 1] * az
        c[i] = r[0, 2] * ax + r[1, 2] * ay + r[2, 2] * az
        oo[i] = (t[0] - p[0]) * ax + (t[1] - p[1]) * ay + (t[2] - p[2]) * az
    # per axis: the slab's planes as distances along the axis from the camera, and whether the camera
    # is outside the slab (a ray parallel to it then misses)
    n0, n1, n2 = -p[3] - oo[0], -p[4] - oo[1], -p[5] - oo[2]
    f0, f1, f2 = p[3] - oo[0], p[4] - oo[1], p[5] - oo[2]
    out0, out1, out2 = n0 > 0.0 or f0 < 0.0, n1 > 0.0 or f1 < 0.0, n2 > 0.0 or f2 < 0.0
    a0, a1, a2 = a[0], a[1], a[2]
    inf = math.inf
    for v in range(v0, v1):
        y = (v - cy) / fy
        c0, c1, c2 = b[0] * y + c[0], b[1] * y + c[1], b[2] * y + c[2]
        # a slice indexed from 0: the index is known non-negative (no wraparound select), which the
        # loop vectorizer needs
        row = out[v, u0:u1]
        for i in range(u1 - u0):
            x = (u0 + i - cx) / fx
            d0, d1, d2 = a0 * x + c0, a1 * x + c1, a2 * x + c2
            s0, s1, s2 = abs(d0) < 1e-15, abs(d1) < 1e-15, abs(d2) < 1e-15
            t10, t20 = n0 / d0, f0 / d0
            t11, t21 = n1 / d1, f1 / d1
            t12, t22 = n2 / d2, f2 / d2
            lo = max(-inf if s0 else min(t10, t20), -inf if s1 else min(t11, t21),
                     -inf if s2 else min(t12, t22))
            hi = min(inf if s0 else max(t10, t20), inf if s1 else max(t11, t21),
                     inf if s2 else max(t12, t22))
            miss = (s0 and out0) or (s1 and out1) or (s2 and out2) or lo > hi + 1e-12 * (1.0 + abs(hi))
            hit = inf if miss else (lo if lo > _EPS else (hi if hi > _EPS else inf))
            row[i] = min(row[i], hit)


# numpy's error model and a row slice: the loop compiles to SIMD code, as _box_pixels'
@numba.njit(cache=True, fastmath=_FAST, error_model="numpy")
def _sphere_pixels(r: F64, t: F64, fx: float, fy: float, cx: float, cy: float, p: F64, u0: int, u1: int,
                   v0: int, v1: int, out: F64) -> None:
    """_sphere over a pixel window without branches (the user's head and joints: a per-pixel call
    to _hit cost about 40 ns a pixel)."""
    ocx, ocy, ocz = t[0] - p[0], t[1] - p[1], t[2] - p[2]
    c = ocx * ocx + ocy * ocy + ocz * ocz - p[3] * p[3]
    inf = math.inf
    for v in range(v0, v1):
        y = (v - cy) / fy
        row = out[v, u0:u1]
        for i in range(u1 - u0):
            dx, dy, dz = _pixel_ray(r, (u0 + i - cx) / fx, y)
            a = dx * dx + dy * dy + dz * dz
            b = ocx * dx + ocy * dy + ocz * dz
            h = b * b - a * c
            sq = math.sqrt(max(h, 0.0))
            near, far = (-b - sq) / a, (-b + sq) / a
            hit = near if near > _EPS else (far if far > _EPS else inf)
            row[i] = min(row[i], inf if h < 0.0 or a == 0.0 else hit)


# numpy's error model: the first pass over a row compiles to SIMD code (see _box_pixels)
@numba.njit(cache=True, fastmath=_FAST, error_model="numpy")
def _segment_pixels(kind: int, r: F64, t: F64, fx: float, fy: float, cx: float, cy: float, p: F64, u0: int,
                    u1: int, v0: int, v1: int, out: F64) -> None:
    """A capsule or cylinder over a pixel window: a ray that misses the infinite cylinder round the axis
    misses the primitive (caps and end spheres lie inside it); one entering through the side has that
    entry as its first hit; for a capsule, a ray entering the side beyond an end first hits an end
    sphere (it crosses that end's disc, inside the sphere, before it could reach the side within the
    segment), so only the two spheres are tested; the rest (caps, rays along the axis) go to _hit.
    Misses and side hits are settled for a whole row in a branch-free pass, the rest one by one."""
    bax, bay, baz = p[3] - p[0], p[4] - p[1], p[5] - p[2]
    oax, oay, oaz = t[0] - p[0], t[1] - p[1], t[2] - p[2]
    rad = p[6]
    baba = bax * bax + bay * bay + baz * baz
    baoa = bax * oax + bay * oay + baz * oaz
    c = baba * (oax * oax + oay * oay + oaz * oaz) - baoa * baoa - rad * rad * baba
    inf = math.inf
    side = np.empty(max(u1 - u0, 0))  # per pixel of a row: side entry, inf (miss), -2 (end spheres), -1
    for v in range(v0, v1):
        y = (v - cy) / fy
        row = out[v, u0:u1]
        for i in range(u1 - u0):
            dx, dy, dz = _pixel_ray(r, (u0 + i - cx) / fx, y)
            bard = bax * dx + bay * dy + baz * dz
            a = baba * (dx * dx + dy * dy + dz * dz) - bard * bard
            b = baba * (dx * oax + dy * oay + dz * oaz) - baoa * bard
            h = b * b - a * c
            hit = (-b - math.sqrt(max(h, 0.0))) / a
            on_side = hit > _EPS and -1e-12 * baba <= baoa + hit * bard <= baba * (1.0 + 1e-12)
            lateral = a > 1e-15
            ends = kind == CAPSULE and lateral and hit > _EPS  # entered the side beyond an end (-2)
            rest = -2.0 if ends else -1.0
            side[i] = inf if lateral and h < 0.0 else (hit if lateral and on_side else rest)
        for i in range(u1 - u0):
            hit = side[i]
            if hit < 0.0:
                dx, dy, dz = _pixel_ray(r, (u0 + i - cx) / fx, y)
                if hit == -2.0:
                    hit = min(_sphere(oax, oay, oaz, dx, dy, dz, rad),
                              _sphere(t[0] - p[3], t[1] - p[4], t[2] - p[5], dx, dy, dz, rad))
                else:
                    hit = _hit(kind, p, t[0], t[1], t[2], dx, dy, dz)
            if hit < row[i]:
                row[i] = hit
