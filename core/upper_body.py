"""The user's upper body from one depth frame: head, shoulders and torso in the linkage base frame.

NiTE2, the skeleton tracker the paper used, is proprietary and no longer distributed, so the core has
its own. Per frame: back-project every pixel into the base frame through the Kinect's pose (robot
description), keep the points behind the robot above the floor, take the nearest person-sized cluster
(by range, then laterally), then read the joints off its shape:
- shoulder height: where the body, seen from the top down, first gets wider than a head;
- shoulder axis: the chest's front line in the top view (so turns of the user are followed); the
  joints sit SHOULDER_INSET inside the shoulder band's ends along it and TORSO_DEPTH behind that front;
- torso: midway between the shoulders, SPINE_DROP below them;
- head: the centre of what is above the shoulders, unless the head leaves the picture.
The body constants are an adult's (they match pybullet_world/person.py's model); calibrate them per
user on the robot. Left and right are the user's own, assuming they face the robot (turns up to about
±90°): their left shoulder is on the robot's left (+y).
Confidence is the share of the chest band that is visible; below MIN_CONFIDENCE, or when the user is
cut by the image's side, the user is lost, with a reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]

BEHIND = 0.3  # m: points closer behind the robot than this are the lead itself
MAX_RANGE = 3.0  # m: the user is looked for within this distance behind the robot
MAX_SIDE = 1.5  # m: and this far to either side
RANGE_BIN = 0.05  # m
SIDE_BIN = 0.05  # m
MIN_POINTS = 40  # points in a range bin for it to hold something
PERSON_WIDTH = (0.20, 1.10)  # m: lateral extent of a person's upper body (arms in)
MAX_GAP = 5  # side bins: a person seen past a post or a pole is still one person
MIN_TOP = 1.20  # m above the floor: a person's shoulders are higher than this
HEAD_WIDTH = 0.30  # m: narrower than this (top view diagonal), above the shoulders, is the head
NECK_RADIUS = 0.13  # m: points farther than this from the neck's axis, at shoulder height, are shoulders
SHOULDER_WIDTH = 0.36  # m between the shoulder joints: places the far shoulder of a turned user
TURNED = math.radians(12.0)  # beyond this the far shoulder's end is hidden behind the body
SHOULDER_INSET = 0.045  # m: the shoulder joint inside the shoulder's outer surface (deltoid)
SHOULDER_DROP = 0.06  # m: and below its top
TORSO_DEPTH = 0.11  # m: half the chest's depth
SPINE_DROP = 0.215  # m: the torso joint (mid-spine) below the shoulder line
HEAD_RADIUS = 0.11  # m
CHEST_BAND = (0.30, 0.04)  # m below the shoulder tops: the band that measures visibility
MIN_CONFIDENCE = 0.35
TOP_MARGIN = 0.08  # m: shoulders nearer than this to the picture's top edge are not measured there
EDGE_MARGIN = 0.02  # of the width: a Kinect has no reading in its 8 (of 640) rightmost columns


@dataclass(frozen=True)
class UpperBody:
    timestamp_us: int
    tracked: bool
    reason: str  # why not tracked ("" when tracked)
    confidence: float  # 0..1: the visible share of the chest
    left_shoulder: F64 | None = None  # base frame, m
    right_shoulder: F64 | None = None
    torso: F64 | None = None
    head: F64 | None = None  # None also when the head is out of the picture
    distance: float | None = None  # m: horizontal distance from the base frame's origin to the torso


def _lost(ts: int, reason: str, confidence: float = 0.0) -> UpperBody:
    return UpperBody(ts, False, reason, confidence)


class UpperBodyTracker:
    """Each frame is read on its own, so recovery after a loss is immediate; the one thing kept is the
    user's shoulder height, from frames where the shoulders are well inside the picture, for frames
    where they reach its top (a user nearer than about 0.8 m). A lost user forgets it."""

    def __init__(self, rotation: F64, translation: F64, fov: tuple[float, float], floor_z: float) -> None:
        """rotation/translation: the depth camera's optical frame in the base frame (p = R c + t);
        fov: (horizontal, vertical) in radians as the device reports it; floor_z: the floor's height in
        the base frame."""
        self.rotation = np.asarray(rotation, dtype=np.float64)
        self.translation = np.asarray(translation, dtype=np.float64)
        self.fov = fov
        self.floor_z = floor_z
        self._rays: dict[tuple[int, int, int, int, int, int], F32] = {}
        self.shoulder_height: float | None = None  # m above the floor, while the user is tracked

    def rays(self, full: tuple[int, int], shape: tuple[int, int], origin: tuple[int, int]) -> F32:
        """Base-frame direction of each pixel per metre of depth, (3, h*w), for a frame `shape` cut at
        `origin` from a `full` (width, height) image. Pixel (u, v) looks along ((u - cx)/fx, (v - cy)/fy, 1)
        with cx = width/2: OpenNI's convert_depth_to_world convention."""
        key = (*full, *shape, *origin)
        if key not in self._rays:
            w, h = full
            fx = w / (2.0 * math.tan(self.fov[0] / 2.0))
            fy = h / (2.0 * math.tan(self.fov[1] / 2.0))
            v, u = np.mgrid[origin[1]:origin[1] + shape[0], origin[0]:origin[0] + shape[1]]
            cam = np.stack([(u.ravel() - w / 2.0) / fx, (v.ravel() - h / 2.0) / fy, np.ones(u.size)])
            self._rays[key] = (self.rotation @ cam).astype(np.float32)
        return self._rays[key]

    def track(self, depth_mm: NDArray[np.uint16], timestamp_us: int, full: tuple[int, int] | None = None,
              origin: tuple[int, int] = (0, 0)) -> UpperBody:
        """The user in one frame. `full` and `origin` describe a cropped frame (default: not cropped)."""
        body = self._track(depth_mm, timestamp_us, full, origin)
        if not body.tracked:
            self.shoulder_height = None
        return body

    def _track(self, depth_mm: NDArray[np.uint16], timestamp_us: int, full: tuple[int, int] | None,
               origin: tuple[int, int]) -> UpperBody:
        h, w = depth_mm.shape
        full = full or (w, h)
        flat = depth_mm.ravel()
        rays = self.rays(full, (h, w), origin)
        t = self.translation.astype(np.float32)
        z = flat.astype(np.float32) * np.float32(0.001)
        x = rays[0] * z + t[0]  # dense: cheaper than gathering first
        idx = np.flatnonzero((flat > 0) & (x < -BEHIND) & (x > -MAX_RANGE))
        z, x = z[idx], x[idx]
        y = rays[1, idx] * z + t[1]
        up = rays[2, idx] * z + (t[2] - np.float32(self.floor_z))  # height above the floor
        keep = (np.abs(y) < MAX_SIDE) & (up > 0.25) & (up < 2.3)
        idx, x, y, up = idx[keep], x[keep], y[keep], up[keep]
        if idx.size < MIN_POINTS:
            return _lost(timestamp_us, "nobody behind the robot")
        person = self._nearest_person(x, y, up)
        if person is None:
            return _lost(timestamp_us, "no person-sized shape behind the robot")
        idx, x, y, up = idx[person], x[person], y[person], up[person]
        cols = idx % w + origin[0]
        rows = idx // w + origin[1]
        return self._joints(timestamp_us, x, y, up, cols, rows.min() <= 1, full)

    def _nearest_person(self, x: F32, y: F32, up: F32) -> NDArray[np.bool_] | None:
        """Mask of the nearest cluster that is person-sized: contiguous occupied range bins, then the
        contiguous lateral run nearest the robot's axis."""
        rbin = ((-x - BEHIND) / RANGE_BIN).astype(np.int64)
        counts = np.bincount(rbin)
        occupied = counts >= MIN_POINTS
        start = 0
        while start < counts.size:
            if not occupied[start]:
                start += 1
                continue
            end = start
            while end + 1 < counts.size and occupied[end + 1]:
                end += 1
            # bins with a few points next to the cluster (edges, arms) belong to it too
            lo, hi = max(start - 1, 0), end + 1
            sel = (rbin >= lo) & (rbin <= hi)
            mask = self._lateral_person(y, up, sel)
            if mask is not None:
                return mask
            start = end + 1
        return None

    def _lateral_person(self, y: F32, up: F32, sel: NDArray[np.bool_]) -> NDArray[np.bool_] | None:
        ybin = ((y + MAX_SIDE) / SIDE_BIN).astype(np.int64)
        counts = np.bincount(ybin[sel], minlength=int(2 * MAX_SIDE / SIDE_BIN) + 1)
        occupied = counts > 2
        runs: list[tuple[int, int]] = []
        for k in np.flatnonzero(occupied):
            if runs and k - runs[-1][1] <= MAX_GAP + 1:
                runs[-1] = (runs[-1][0], int(k))
            else:
                runs.append((int(k), int(k)))
        centre = MAX_SIDE / SIDE_BIN
        for a, b in sorted(runs, key=lambda r: min(abs(r[0] - centre), abs(r[1] - centre))):
            width = (b - a + 1) * SIDE_BIN
            if not PERSON_WIDTH[0] <= width <= PERSON_WIDTH[1]:
                continue
            mask = sel & (ybin >= a) & (ybin <= b)
            if np.count_nonzero(mask) >= MIN_POINTS and float(np.percentile(up[mask], 99)) >= MIN_TOP:
                return mask
        return None

    def _joints(self, ts: int, x: F32, y: F32, up: F32, cols: NDArray[np.int64], head_cut: bool,
                full: tuple[int, int]) -> UpperBody:
        top = float(up.max())
        shoulder_top = _shoulder_top(x, y, up, top)
        if shoulder_top is None:
            at_side = _at_side(cols, full[0])
            return _lost(ts, "the user's shoulders leave the field of view" if at_side else
                         "no shoulders in the picture")
        shoulders_cut = head_cut and shoulder_top > top - TOP_MARGIN
        if not shoulders_cut:
            h = self.shoulder_height
            self.shoulder_height = shoulder_top if h is None else h + 0.2 * (shoulder_top - h)
        elif self.shoulder_height is not None:
            shoulder_top = max(shoulder_top, self.shoulder_height)

        # The chest's front, in the top view: the nearest point of each 2 cm lateral slice, fitted by a
        # line over the middle of the chest (the arms and a turned body's side stay out of it).
        chest = (up > shoulder_top - CHEST_BAND[0]) & (up <= shoulder_top - CHEST_BAND[1])
        if np.count_nonzero(chest) < MIN_POINTS:
            return _lost(ts, "the chest is hidden")
        fit = _front_line(x[chest], y[chest])
        if fit is None:
            return _lost(ts, "the chest is hidden")
        a0, slope = fit
        ax = np.array([slope, 1.0]) / math.hypot(slope, 1.0)  # shoulder axis, to the robot's left
        normal = np.array([-ax[1], ax[0]])  # horizontal, away from the robot (its x is negative)

        # Shoulder ends along that axis, in the band just under the shoulder tops.
        band = (up > shoulder_top - 0.12) & (up <= shoulder_top)
        if _at_side(cols[band], full[0]):
            return _lost(ts, "the user's shoulders leave the field of view")
        origin = np.array([a0, 0.0])  # a point of the chest's front line
        sb = (x[band] - origin[0]) * ax[0] + (y[band] - origin[1]) * ax[1]
        # the ends of each 2 cm slice, medians over the slices: robust to how densely an end is seen
        sl = ((shoulder_top - up[band]) / 0.02).astype(np.int64)
        lo = np.full(int(sl.max()) + 1, np.inf, dtype=np.float32)
        hi = np.full(lo.size, -np.inf, dtype=np.float32)
        np.minimum.at(lo, sl, sb)
        np.maximum.at(hi, sl, sb)
        seen = np.isfinite(lo)
        s_lo, s_hi = float(np.median(lo[seen])), float(np.median(hi[seen]))
        z_sh = shoulder_top - SHOULDER_DROP + self.floor_z

        def on_body(along: float, height: float) -> F64:
            p = origin + along * ax + TORSO_DEPTH * normal
            return np.array([p[0], p[1], height])

        s_left, s_right = s_hi - SHOULDER_INSET, s_lo + SHOULDER_INSET
        # Turned away from the camera's line of sight (not the robot's axis: a user off to one side is
        # seen obliquely), the nearer shoulder is seen whole and the far one is placed from it.
        chest_at = origin + 0.5 * (s_lo + s_hi) * ax
        sight = math.atan2(self.translation[1] - chest_at[1], self.translation[0] - chest_at[0])
        turn = math.remainder(-math.atan(slope) - sight, 2 * math.pi)  # facing, relative to the sight line
        if turn > TURNED:  # turned to its left: the user's right shoulder is the nearer
            s_left = s_right + SHOULDER_WIDTH
        elif turn < -TURNED:
            s_right = s_left - SHOULDER_WIDTH
        left = on_body(s_left, z_sh)
        right = on_body(s_right, z_sh)
        torso = on_body((s_left + s_right) / 2.0, z_sh - SPINE_DROP)

        # Confidence: chest points against what an unoccluded chest shows at this distance.
        rng = float(math.hypot(*torso[:2]))
        fx = full[0] / (2.0 * math.tan(self.fov[0] / 2.0))
        fy = full[1] / (2.0 * math.tan(self.fov[1] / 2.0))
        chest_width = s_left - s_right
        expected = chest_width * (CHEST_BAND[0] - CHEST_BAND[1]) * fx * fy / (rng * rng)
        confidence = float(min(1.0, np.count_nonzero(chest) / max(expected, 1.0)))
        if shoulders_cut and self.shoulder_height is None:
            confidence *= 0.5  # shoulders at the picture's top and never seen whole: a guessed height
        if confidence < MIN_CONFIDENCE:
            return _lost(ts, "the user is hidden", confidence)

        head = None
        above = up > shoulder_top + 0.04
        if not head_cut and np.count_nonzero(above) >= MIN_POINTS:
            hs = (x[above] - origin[0]) * ax[0] + (y[above] - origin[1]) * ax[1]
            hn = (x[above] - origin[0]) * normal[0] + (y[above] - origin[1]) * normal[1]
            p = origin + float(np.median(hs)) * ax + (float(np.percentile(hn, 5)) + HEAD_RADIUS) * normal
            head = np.array([p[0], p[1], top - HEAD_RADIUS + self.floor_z])
        return UpperBody(ts, True, "", confidence, left, right, torso, head, rng)


def _shoulder_top(x: F32, y: F32, up: F32, top: float) -> float | None:
    """Height of the shoulders' top: scanning down from `top` in 2 cm slices, the first slice wider than a
    head, refined to its highest point away from the neck's axis. None if no slice is that wide."""
    upper = up > top - 0.6  # the shoulders are within 0.6 m of the top
    ux, uy, uu = x[upper], y[upper], up[upper]
    sl = ((top - uu) / 0.02).astype(np.int64)
    n = int(sl.max()) + 1
    extent = np.zeros(n, dtype=np.float32)  # squared diagonal of each slice's top view
    for coord in (ux, uy):
        lo = np.full(n, np.inf, dtype=np.float32)
        hi = np.full(n, -np.inf, dtype=np.float32)
        np.minimum.at(lo, sl, coord)
        np.maximum.at(hi, sl, coord)
        extent += (hi - lo) ** 2
    # the diagonal, not the lateral extent, so that a turned user's shoulders count as wide
    wide = np.flatnonzero((np.bincount(sl, minlength=n) >= 5) & (extent > HEAD_WIDTH**2))
    if not wide.size:
        return None
    k = int(wide[0])
    neck = sl < k
    hx = float(np.median(ux[neck] if neck.any() else ux))
    hy = float(np.median(uy[neck] if neck.any() else uy))
    near = (sl >= k - 2) & (sl <= k) & ((ux - hx) ** 2 + (uy - hy) ** 2 > NECK_RADIUS**2)
    return float(uu[near].max()) if near.any() else top - 0.02 * k


def _at_side(cols: NDArray[np.int64], width: int) -> bool:
    margin = max(2, math.ceil(EDGE_MARGIN * width))
    return bool(cols.min() < margin or cols.max() >= width - margin)


def _front_line(x: F32, y: F32) -> tuple[float, float] | None:
    """(a, b) of the line x = a + b y through the front-most point of each lateral slice of the middle
    60% of the chest; slices far off the first fit (an arm held in front) are left out of the second."""
    sl = ((y - y.min()) / 0.02).astype(np.int64)
    front = np.full(int(sl.max()) + 1, -np.inf, dtype=np.float32)
    np.maximum.at(front, sl, x)
    ys = y.min() + 0.02 * (np.arange(front.size) + 0.5)
    n = front.size
    mid = np.isfinite(front) & (np.arange(n) >= 0.2 * n) & (np.arange(n) <= 0.8 * n)
    if np.count_nonzero(mid) < 4:
        return None
    b, a = np.polyfit(ys[mid], front[mid], 1)
    good = mid & (np.abs(front - (a + b * ys)) < 0.03)
    if np.count_nonzero(good) >= 4:
        b, a = np.polyfit(ys[good], front[good], 1)
    return float(a), float(b)
