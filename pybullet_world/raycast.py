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

    def cast(self, origins: ArrayLike, directions: ArrayLike, max_range: float = math.inf) -> F64:
        """Distance along each ray to the first hit (in units of |direction|), inf where nothing is hit
        within max_range. origins: (3,) or (N, 3); directions: (N, 3)."""
        d = np.ascontiguousarray(np.asarray(directions, float).reshape(-1, 3))
        o = np.ascontiguousarray(np.broadcast_to(np.asarray(origins, float), d.shape))
        out = np.empty(len(d))
        _cast(o, d, self._kinds, self._rows, self._bounds, float(max_range), out)
        return out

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
def _pixel_window(b: F64, r: F64, t: F64, fx: float, fy: float, cx: float, cy: float, width: int,
                  height: int) -> tuple[int, int, int, int]:
    """A conservative pixel rectangle [u0, u1) x [v0, v1) covering the projection of the bounds b."""
    if b[0] == -math.inf:
        return 0, width, 0, height
    xlo = ylo = math.inf
    xhi = yhi = -math.inf
    behind = 0
    for c in range(8):
        px = (b[3] if c & 1 else b[0]) - t[0]
        py = (b[4] if c & 2 else b[1]) - t[1]
        pz = (b[5] if c & 4 else b[2]) - t[2]
        # corner in the optical frame: R^T (p - t)
        z = r[0, 2] * px + r[1, 2] * py + r[2, 2] * pz
        if z <= 1e-6:
            behind += 1
            continue
        x = (r[0, 0] * px + r[1, 0] * py + r[2, 0] * pz) / z
        y = (r[0, 1] * px + r[1, 1] * py + r[2, 1] * pz) / z
        xlo, xhi, ylo, yhi = min(xlo, x), max(xhi, x), min(ylo, y), max(yhi, y)
    if behind == 8:
        return 0, 0, 0, 0
    if behind:
        return 0, width, 0, height  # straddles the image plane: no finite bound (rare, safe)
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
        u0, u1, v0, v1 = _pixel_window(bounds[j], r, t, fx, fy, cx, cy, width, height)
        for v in range(v0, v1):
            y = (v - cy) / fy
            for u in range(u0, u1):
                x = (u - cx) / fx
                dx = r[0, 0] * x + r[0, 1] * y + r[0, 2]
                dy = r[1, 0] * x + r[1, 1] * y + r[1, 2]
                dz = r[2, 0] * x + r[2, 1] * y + r[2, 2]
                hit = _hit(kind, p, t[0], t[1], t[2], dx, dy, dz)
                if hit < out[v, u]:
                    out[v, u] = hit
