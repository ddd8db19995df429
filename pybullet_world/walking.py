"""How the user walks behind the lead: at their own pace, corrected by what the handle makes them feel.

Pure math on the floor plane (no pybullet), one step at a time (docs/world.md, "User"). With d the
horizontal distance from the pelvis to the lead base:
- along the line to the lead base the user walks at their pace inside a comfortable band
  [near, far]; nearer than `near` they hold back (the pace falls linearly to 0 at `stop`: where they
  stand behind a robot that stands); farther than `far` the lead pulls them (a soft spring:
  (d - far) / pull_time more); kept waiting by a robot that stands for `patience`, they step back
  to `near` (at most `back_speed`), giving it room (and its Kinect the view of them);
- across that line they step round towards the point right behind the robot (on its axis, at their
  distance), the angle off its axis decaying with a time constant `side_time`: at a turn they lag,
  as a person does, and may leave the Kinect's view;
- speed <= max_speed, acceleration <= max_accel; and they never come nearer than `minimum`: if the
  robot closes in faster than they walk, they step back (the step is not part of their gait speed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Vec = NDArray[np.float64]


@dataclass(frozen=True)
class Walk:
    near: float = 0.7  # m: the comfortable band's near edge (pelvis to lead base, horizontal)
    far: float = 0.82  # m: its far edge (about where a neutral grip stretches the linkage)
    stop: float = 0.62  # m: a user walking up to a standing robot stops here
    minimum: float = 0.4  # m: never nearer (the robot's deck ends 0.1 m behind the lead base)
    patience: float = 2.0  # s a user waits behind a standing robot before stepping back to `near`
    back_speed: float = 0.15  # m/s
    pull_time: float = 2.0  # s: beyond `far`, speed grows by (d - far) / pull_time
    side_time: float = 1.5  # s: time constant of stepping back behind the robot
    max_speed: float = 1.6  # m/s
    max_accel: float = 1.5  # m/s^2

    def __post_init__(self) -> None:
        if not 0.0 < self.minimum <= self.stop < self.near <= self.far:
            raise ValueError(f"walk: need 0 < minimum <= stop < near <= far, got {self.minimum}, "
                             f"{self.stop}, {self.near}, {self.far}")
        if min(self.pull_time, self.side_time, self.max_speed, self.max_accel, self.back_speed) <= 0.0:
            raise ValueError("walk: time constants and limits must be positive")

    def speed_along(self, d: float, pace: float, waited: float = 0.0) -> float:
        """The speed the user means to walk at towards the lead base (m/s, negative: stepping back), at
        distance d, kept waiting `waited` s by a standing robot."""
        if waited >= self.patience and d < self.near:
            return -min(self.back_speed, (self.near - d) / self.side_time)
        stop = self.near if waited >= self.patience else self.stop
        hold = min(1.0, max(0.0, (d - stop) / (self.near - stop))) if stop < self.near else 0.0
        pull = max(0.0, d - self.far) / self.pull_time
        return min(self.max_speed, max(0.0, pace) * hold + pull)


def _unit(v: Vec) -> Vec:
    n = math.hypot(float(v[0]), float(v[1]))
    return v / n if n > 1e-9 else np.array([1.0, 0.0])


def step(walk: Walk, position: Vec, velocity: Vec, base: Vec, robot_heading: float, pace: float,
         dt: float, waited: float = 0.0) -> tuple[Vec, Vec]:
    """The user's new (position, velocity) after dt, following the lead base `base` (world xy); `waited`:
    s the robot has stood still."""
    to_base = base - position
    d = math.hypot(float(to_base[0]), float(to_base[1]))
    along = _unit(to_base)
    # the angle of the user, seen from the lead base, off the robot's backward axis (CCW positive)
    off = math.remainder(math.atan2(-float(to_base[1]), -float(to_base[0])) - robot_heading - math.pi,
                         2 * math.pi)
    round_ccw = np.array([along[1], -along[0]])  # moving this way turns the user CCW about the base
    want = walk.speed_along(d, pace, waited) * along - (d * off / walk.side_time) * round_ccw
    n = math.hypot(float(want[0]), float(want[1]))
    if n > walk.max_speed:
        want *= walk.max_speed / n
    dv = want - velocity
    n = math.hypot(float(dv[0]), float(dv[1]))
    if n > walk.max_accel * dt:
        dv *= walk.max_accel * dt / n
    velocity = velocity + dv
    position = position + velocity * dt
    away = position - base
    if math.hypot(float(away[0]), float(away[1])) < walk.minimum:
        position = base + walk.minimum * _unit(away)  # the robot came too near: a step back
    return position, velocity
