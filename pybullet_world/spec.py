"""What the world reads of the robot description, as structural types.

The world may import only `core.protocols` of the core, so the harness loads `core.description` and
hands the object in; these protocols name the fields the world uses (a `RobotDescription` satisfies them).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np
from numpy.typing import NDArray


class DhRow(Protocol):
    """The constant part of a standard DH row."""

    @property
    def alpha(self) -> float: ...
    @property
    def a(self) -> float: ...
    @property
    def d(self) -> float: ...


class Joint(DhRow, Protocol):
    @property
    def name(self) -> str: ...
    @property
    def lower(self) -> float: ...
    @property
    def upper(self) -> float: ...
    def raw_from_theta(self, theta: float) -> float: ...


class FixedRow(DhRow, Protocol):
    @property
    def theta(self) -> float: ...


class Linkage(Protocol):
    @property
    def joints(self) -> Sequence[Joint]: ...
    @property
    def imu(self) -> FixedRow: ...
    @property
    def mount(self) -> NDArray[np.float64]: ...


class Kinect(Protocol):
    @property
    def rotation(self) -> NDArray[np.float64]: ...
    @property
    def translation(self) -> NDArray[np.float64]: ...


class Base(Protocol):
    @property
    def diameter(self) -> float: ...
    @property
    def wheel_radius(self) -> float: ...
    @property
    def track_width(self) -> float: ...
    @property
    def mass(self) -> float: ...


class Mounted(Protocol):
    @property
    def xyz(self) -> NDArray[np.float64]: ...


class User(Protocol):
    @property
    def upper_arm(self) -> float: ...
    @property
    def lower_arm(self) -> float: ...
    @property
    def handedness(self) -> str: ...


class Description(Protocol):
    @property
    def linkage(self) -> Linkage: ...
    @property
    def kinect(self) -> Kinect: ...
    @property
    def base(self) -> Base: ...
    @property
    def laser(self) -> Mounted: ...
    @property
    def stargazer(self) -> Mounted: ...
    @property
    def user(self) -> User: ...
