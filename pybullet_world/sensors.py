"""The UTM-30LX's scan fan; the Kinect's pinhole is raycast.Intrinsics.kinect_v1."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

LASER_STEPS = 1081  # -135 deg .. +135 deg at 0.25 deg (UTM-30LX, Table 4)
LASER_FIRST = math.radians(-135.0)
LASER_STEP = math.radians(0.25)
LASER_RANGE = 30.0  # m

KINECT_RANGE = 10.0  # m: beyond every wall of the lab; the emulator applies the device's own limits


def laser_angles() -> NDArray[np.float64]:
    return LASER_FIRST + LASER_STEP * np.arange(LASER_STEPS, dtype=np.float64)


