"""Ray geometry of the two range sensors: the UTM-30LX's scan fan and the Kinect's depth pinhole."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

LASER_STEPS = 1081  # -135 deg .. +135 deg at 0.25 deg (UTM-30LX, Table 4)
LASER_FIRST = math.radians(-135.0)
LASER_STEP = math.radians(0.25)
LASER_RANGE = 30.0  # m

KINECT_FOCAL_640 = 575.8  # px: Kinect v1 depth camera, OpenNI's 58.1 deg horizontal field of view
KINECT_RANGE = 10.0  # m: further than any wall of the lab; the emulator applies the real 0.5-4 m limits


def laser_angles() -> NDArray[np.float64]:
    return LASER_FIRST + LASER_STEP * np.arange(LASER_STEPS, dtype=np.float64)


def laser_directions() -> NDArray[np.float64]:
    """Unit rays in the laser's frame (= robot axes): CCW angle from x in the horizontal plane."""
    a = laser_angles()
    return np.column_stack([np.cos(a), np.sin(a), np.zeros_like(a)])


@dataclass(frozen=True)
class Pinhole:
    """Kinect v1 depth intrinsics; pixel centres at integer (u, v), u right, v down."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def kinect(cls, width: int) -> Pinhole:
        if width not in (160, 320, 640):
            raise ValueError(f"the Kinect's depth modes are 640x480, 320x240, 160x120; got width {width}")
        f = KINECT_FOCAL_640 * width / 640
        height = width * 3 // 4
        return cls(width, height, f, f, (width - 1) / 2, (height - 1) / 2)

    def rays(self) -> NDArray[np.float64]:
        """(height*width, 3) optical-frame rays with z = 1, row-major from the top-left pixel: a hit at
        ray parameter s lies at depth s."""
        u, v = np.meshgrid(np.arange(self.width), np.arange(self.height))
        return np.column_stack([((u - self.cx) / self.fx).ravel(), ((v - self.cy) / self.fy).ravel(),
                                np.ones(u.size)])
