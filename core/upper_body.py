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

from core import upper_body_kernels as kern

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
# the above for the compiled search (low, high: m above the floor, the heights where the user is looked for)
SEARCH = kern.Search(behind=BEHIND, max_range=MAX_RANGE, max_side=MAX_SIDE, low=0.25, high=2.3,
                     range_bin=RANGE_BIN, side_bin=SIDE_BIN, min_points=MIN_POINTS, min_width=PERSON_WIDTH[0],
                     max_width=PERSON_WIDTH[1], max_gap=MAX_GAP, min_top=MIN_TOP)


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
        rays = self.rays(full, (h, w), origin)
        t = self.translation.astype(np.float32)
        cols, rows, x, y, up = kern.keep_points(np.ascontiguousarray(depth_mm), rays, t, float(self.floor_z),
                                                origin, SEARCH)
        if x.size < MIN_POINTS:
            return _lost(timestamp_us, "nobody behind the robot")
        person = kern.nearest_person(x, y, up, SEARCH)
        if not person.size:
            return _lost(timestamp_us, "no person-sized shape behind the robot")
        cols, rows, x, y, up = kern.take(person, cols, rows, x, y, up)
        head_cut = bool(rows[0] <= 1)  # rows ascend (pixel order): the first is the highest
        return self._joints(timestamp_us, x, y, up, cols, head_cut, full)

    def _joints(self, ts: int, x: F32, y: F32, up: F32, cols: NDArray[np.int32], head_cut: bool,
                full: tuple[int, int]) -> UpperBody:
        top = float(up.max())
        shoulder_top = kern.shoulder_top(x, y, up, top, HEAD_WIDTH, NECK_RADIUS)
        if math.isnan(shoulder_top):
            at_side = _at_side(int(cols.min()), int(cols.max()), full[0])
            return _lost(ts, "the user's shoulders leave the field of view" if at_side else
                         "no shoulders in the picture")
        shoulders_cut = head_cut and shoulder_top > top - TOP_MARGIN
        if not shoulders_cut:
            h = self.shoulder_height
            self.shoulder_height = shoulder_top if h is None else h + 0.2 * (shoulder_top - h)
        elif self.shoulder_height is not None:
            shoulder_top = max(shoulder_top, self.shoulder_height)

        # The points the joints are read from: the chest, the band just under the shoulder tops, the head.
        chest, band, above = kern.height_bands(
            x, y, up, cols, (shoulder_top - CHEST_BAND[0], shoulder_top - CHEST_BAND[1]),
            (shoulder_top - 0.12, shoulder_top), shoulder_top + 0.04)

        # The chest's front, in the top view: the nearest point of each 2 cm lateral slice, fitted by a
        # line over the middle of the chest (the arms and a turned body's side stay out of it).
        n_chest = chest[0].size
        if n_chest < MIN_POINTS:
            return _lost(ts, "the chest is hidden")
        a0, slope = kern.front_line(*chest)
        if math.isnan(slope):
            return _lost(ts, "the chest is hidden")
        ax = np.array([slope, 1.0]) / math.hypot(slope, 1.0)  # shoulder axis, to the robot's left
        normal = np.array([-ax[1], ax[0]])  # horizontal, away from the robot (its x is negative)

        # Shoulder ends along that axis, in the band just under the shoulder tops.
        origin = np.array([a0, 0.0])  # a point of the chest's front line
        if not band[0].size:  # a kept shoulder height above this user: forget it (track() does)
            return _lost(ts, "the shoulders are not at the height kept for them")
        col_lo, col_hi, s_lo, s_hi = kern.shoulder_band(*band, shoulder_top, (a0, 0.0), (ax[0], ax[1]))
        if _at_side(col_lo, col_hi, full[0]):
            return _lost(ts, "the user's shoulders leave the field of view")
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
        confidence = float(min(1.0, n_chest / max(expected, 1.0)))
        if shoulders_cut and self.shoulder_height is None:
            confidence *= 0.5  # shoulders at the picture's top and never seen whole: a guessed height
        if confidence < MIN_CONFIDENCE:
            return _lost(ts, "the user is hidden", confidence)

        head = None
        if not head_cut and above[0].size >= MIN_POINTS:
            along, front = kern.head_centre(*above, (a0, 0.0), (ax[0], ax[1]), (normal[0], normal[1]))
            p = origin + along * ax + (front + HEAD_RADIUS) * normal
            head = np.array([p[0], p[1], top - HEAD_RADIUS + self.floor_z])
        return UpperBody(ts, True, "", confidence, left, right, torso, head, rng)


def _at_side(first_col: int, last_col: int, width: int) -> bool:
    margin = max(2, math.ceil(EDGE_MARGIN * width))
    return first_col < margin or last_col >= width - margin


def load_kernels() -> None:
    """Compile (first run of a checkout, ~20 s) or load the tracker's numba kernels now, not on the first
    frame: each gets the argument types track() gives it (types, not values, are what is compiled), and
    one point 1 m behind the robot, 1 m above the floor."""
    depth, rays = np.zeros((1, 1), np.uint16), np.zeros((3, 1), np.float32)
    kern.keep_points(depth, rays, np.zeros(3, np.float32), 0.0, (0, 0), SEARCH)
    x, y, up = np.full(1, -1.0, np.float32), np.zeros(1, np.float32), np.ones(1, np.float32)
    c = np.zeros(1, np.int32)
    kern.take(kern.nearest_person(x, y, up, SEARCH), c, c, x, y, up)
    kern.shoulder_top(x, y, up, 1.0, HEAD_WIDTH, NECK_RADIUS)
    kern.height_bands(x, y, up, c, (0.7, 0.96), (0.88, 1.0), 1.04)
    kern.front_line(x, y)
    kern.shoulder_band(x, y, up, c, 1.0, (-1.0, 0.0), (0.0, 1.0))
    kern.head_centre(x, y, (-1.0, 0.0), (0.0, 1.0), (-1.0, 0.0))
