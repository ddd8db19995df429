"""Emulated Kinect v1 depth camera: a stepped state machine from true depth to the frames its driver sends.

The harness hands it truth (the true depth image in metres along the optical axis, rendered by the
world; 0 or inf = no return) and time; it hands back frame messages (firmware_emulators/kinect_wire.py)
for the OpenNI2 driver plugin, at 30 fps on the harness clock, once the driver has asked for a mode.
Kinect-like errors, after Khoshelham & Elberink (2012): depth comes from disparity quantised to 1/8
pixel (so the depth step grows with distance squared) plus a little disparity noise; no reading below
0.5 m or beyond 8 m, nor on the far side of depth edges (the projector's shadow and mixed pixels), nor
in the band at the image's right edge.
"""

from __future__ import annotations

import functools
import math
import statistics
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from core.protocols.stream import DecodeStats
from firmware_emulators.kinect_wire import Mode, ModeDecoder, encode_frame
from firmware_emulators.rx_timeout import TimedReceiver
from firmware_emulators.serial_device import Emission

# Kinect v1 depth camera: 58.5 x 45.6 deg, as the driver plugin reports (HFOV/VFOV properties).
HFOV = math.radians(58.5)
VFOV = math.radians(45.6)
FPS = 30
NATIVE = (640, 480)  # the sensor's own resolution; 320x240 is decimated from it, as on the device
MODES = (Mode(640, 480, FPS), Mode(320, 240, FPS))
MAX_VALUE_MM = 10000  # DEPTH_1_MM ceiling; 16zT corrupts values at or above it, so never send them
MIN_RANGE = 0.5
MAX_RANGE = 8.0
BASELINE = 0.075  # m, projector to IR camera
DISPARITY_STEP = 1.0 / 8.0  # px: the sub-pixel resolution of the disparity
DISPARITY_SIGMA = 0.07  # px
EDGE_JUMP = 0.04  # relative depth jump to a neighbour above which the far pixel has no reading
# The Kinect's depth image has a band of columns at its right edge with no reading (8 of 640). It also
# keeps the library's 16zT encoder exact: that codec garbles a frame's last pixels when a run of equal
# values ends in one that differs (see core/protocols/oni.py).
RIGHT_BAND = 8 / 640


@dataclass(frozen=True)
class DepthTruth:
    """The true depth image (metres along the optical axis; 0 or inf = no return), row-major as the
    unmirrored sensor sees it, at the native 640x480 or at the current mode's size."""

    depth: NDArray[np.float64]


def focal_px(width: int) -> float:
    """Pinhole focal length in pixels for an image `width` wide."""
    return (width / 2.0) / math.tan(HFOV / 2.0)


@functools.cache
def _normal_quantiles() -> NDArray[np.float32]:
    """N(0, 1) at the midpoints of 2^16 equal-probability bins: a 16-bit uniform draw through this table
    is a standard normal draw (tails cut at 4.3 sigma, i.e. 0.3 px of disparity: never reached by the
    1/8 px steps in practice) for a tenth of the cost of numpy's generator."""
    nd = statistics.NormalDist()
    return np.array([nd.inv_cdf((i + 0.5) / 65536) for i in range(65536)], dtype=np.float32)


def noise_draws(shape: tuple[int, int], rng: np.random.Generator) -> NDArray[np.uint16]:
    """One frame's disparity noise as 16-bit uniform draws, one per pixel (`disparity_noise` maps them)."""
    return rng.integers(0, 65536, size=shape, dtype=np.uint16)


def disparity_noise(draws: NDArray[np.uint16]) -> NDArray[np.float32]:
    """Standard normal values of the draws (the kernel looks up only the pixels it reports)."""
    return _normal_quantiles()[draws]


def sense(depth: NDArray[np.float64], rng: np.random.Generator) -> NDArray[np.uint16]:
    """What the Kinect reports for a true depth image at its native resolution: millimetres, 0 = none."""
    return sense_with(depth, noise_draws(depth.shape, rng))


def sense_with(depth: NDArray[np.float64], draws: NDArray[np.uint16]) -> NDArray[np.uint16]:
    """`sense` with the frame's noise draws given."""
    if draws.shape != depth.shape:
        raise ValueError(f"noise is {draws.shape}, depth {depth.shape}")
    out = np.empty(depth.shape, dtype=np.uint16)
    band = depth.shape[1] - round(RIGHT_BAND * depth.shape[1])
    fb = np.float32(focal_px(NATIVE[0]) * BASELINE)
    _sense(np.ascontiguousarray(depth), np.ascontiguousarray(draws, dtype=np.uint16), _normal_quantiles(),
           band, fb, out)
    return out


@numba.njit(cache=True, error_model="numpy")
def _sense(depth: NDArray[np.float64], draws: NDArray[np.uint16], normal: NDArray[np.float32], band: int,
           fb: np.float32, out: NDArray[np.uint16]) -> None:
    """The sensing model pixel by pixel (float32 throughout; one pass instead of numpy's dozen). The
    depth is held with a border of +inf (no neighbour there: never nearer), so the pixel loop has no
    branches and compiles to SIMD code; a pixel without a reading is computed, then set to 0."""
    h, w = depth.shape
    far = np.float32(1e3)  # no return: as if very far
    z = np.full((h + 2, w + 2), np.float32(np.inf))
    for i in range(h):
        zi = z[i + 1]
        for j in range(w):
            d = np.float32(depth[i, j])
            zi[j + 1] = d if np.isfinite(d) and d > 0 else far
    jump, sigma = np.float32(EDGE_JUMP), np.float32(DISPARITY_SIGMA)
    per_step, mm_num = np.float32(1.0 / DISPARITY_STEP), fb * np.float32(1000.0 / DISPARITY_STEP)
    one, zero = np.float32(1.0), np.uint16(0)
    noise = np.empty(w, dtype=np.float32)
    for i in range(h):
        up, row, down, o = z[i], z[i + 1], z[i + 2], out[i]
        for j in range(w):  # the table look-up on its own: a gather would keep the loop below scalar
            noise[j] = normal[draws[i, j]]
        for j in range(w):
            a = row[j + 1]
            # Depth edges: the farther pixel of any 4-neighbour pair that jumps by more than EDGE_JUMP.
            n, s, west, east = up[j + 1], down[j + 1], row[j], row[j + 2]
            edge = ((a > n and a - n > jump * n) or (a > s and a - s > jump * s)
                    or (a > west and a - west > jump * west) or (a > east and a - east > jump * east))
            ok = MIN_RANGE <= a <= MAX_RANGE and j < band and not edge
            disparity = fb / a + sigma * noise[j]
            steps = max(np.rint(disparity * per_step), one)
            mm = np.rint(mm_num / steps)
            o[j] = np.uint16(mm) if ok and mm < MAX_VALUE_MM else zero


class KinectEmulator:
    """The camera. `step(t, rx)` takes the driver's bytes (mode requests) and returns the frames due in
    (t_last, t], each stamped with its exposure time; frame n of the stream is exposed at n/30 s."""

    def __init__(self, seed: int = 0) -> None:
        self._rng = np.random.default_rng(seed)
        self._decoder = TimedReceiver(ModeDecoder())
        self.mode: Mode | None = None  # None until the driver starts a stream
        self.frame_index = 0
        self._truth: DepthTruth | None = None
        self._next_tick: int | None = None  # frame clock tick (1/FPS s) of the next frame

    @property
    def rx_stats(self) -> DecodeStats:
        """What arrived from the driver: mode messages, garbage dropped, unsupported modes."""
        return self._decoder.stats

    def set_truth(self, truth: DepthTruth) -> None:
        self._truth = truth

    def next_event(self) -> float | None:
        return None if self._next_tick is None else self._next_tick / FPS

    def step(self, t: float, rx: bytes = b"") -> list[Emission]:
        for mode in self._decoder.feed(t, rx):
            if mode not in MODES:
                self._decoder.stats.count("unsupported_mode")
                continue
            self.mode = mode
            if self._next_tick is None:
                self._next_tick = math.floor(t * FPS) + 1
        out = []
        while self._next_tick is not None and self._next_tick / FPS <= t:
            tick = self._next_tick
            self._next_tick += 1
            frame = self._frame(tick)
            if frame is not None:
                out.append(Emission(tick / FPS, frame))
        return out

    def skip(self, t: float) -> int:
        """Let the frames due up to `t` pass unsent (a harness that cannot render in time); they still
        take their frame indices, so the host sees the gap. Returns how many were skipped."""
        if self._next_tick is None:
            return 0
        last = math.floor(t * FPS)
        skipped = max(0, last - self._next_tick + 1)
        self._next_tick += skipped
        self.frame_index += skipped
        return skipped

    def _frame(self, tick: int) -> bytes | None:
        if self._truth is None or self.mode is None:
            return None
        depth_mm = self.render(self._truth)
        self.frame_index += 1
        return encode_frame(self.frame_index, round(tick * 1_000_000 / FPS), depth_mm)

    def render(self, truth: DepthTruth) -> NDArray[np.uint16]:
        """The sensed image at the current mode's size (native truth is decimated as the device does)."""
        assert self.mode is not None
        size = (self.mode.height, self.mode.width)
        depth = truth.depth
        if depth.shape == (NATIVE[1], NATIVE[0]) and size != depth.shape:
            step = NATIVE[0] // self.mode.width
            return sense(depth, self._rng)[::step, ::step].copy()
        if depth.shape != size:
            raise ValueError(f"truth is {depth.shape[1]}x{depth.shape[0]}; the mode is "
                             f"{self.mode.width}x{self.mode.height} (or give the native 640x480)")
        return sense(depth, self._rng)
