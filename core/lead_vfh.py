"""Eq. 22-23 with VFH+ (the paper's tests 2 and 3): a target direction and a speed demand -> VFH+'s
h_vfh -> h_e -> v and ω within [control]'s limits (LeadController's ramps).

Decisions (docs/navigation.md):
- O_T enters VFH+'s target: k_t = h_c + O_T' (test 3; O_T' the lead's turn in the CCW yaw, as in
  core/controller.py), and h_e = h_vfh - h_c. In free space VFH+ steers at its target, h_vfh = k_t, so
  h_e = O_T' exactly as eq. 22 with h_vfh := h_c; near an obstacle the user's turn is bent into the
  nearest safe valley, where eq. 22's literal sum (h_vfh + O_T) could point into a blocked sector.
  Test 2 has no user: k_t is the waypoint's bearing.
- Frames: VFH+ works in the odometric frame (its grid must not jump with a fix); the world heading is
  the odometric one plus the localiser's T heading, which cancels in h_e = h_vfh - h_c.
- v <= v_demand cos(h_e), and 0 beyond 90 deg: the robot turns towards a direction before driving
  there, and it only ever translates along its heading, which the laser's -90..90 deg sees.
- No valley (VFH+ "blocked"): hold, a controlled stop within the same limits as any other hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from core.controller import Gains, LeadController, position_error, turn_demand
from core.description import Control, wrap_pi
from core.odometry import Pose2
from core.vfh import Steering, VfhPlus


@dataclass(frozen=True)
class NavCommand:
    v: float  # m/s, forward
    omega: float  # rad/s, CCW
    h_vfh: float  # rad, odometric frame (NaN when VFH+ found no valley)
    h_e: float  # rad, eq. 22 (NaN while held)
    p_e: float  # m, eq. 23 (NaN in test 2, and while held)
    hold: str  # why motion is forbidden ("blocked" from VFH+), "" while moving
    steering: Steering


class VfhController:
    def __init__(self, control: Control, gains: Gains, vfh: VfhPlus) -> None:
        self.ramps = LeadController(control, gains)
        self.vfh = vfh

    def step(self, pose: Pose2, ranges: NDArray[np.float64] | None, angles: NDArray[np.float64] | None,
             target: float, v_demand: float, hold: str = "", p_e: float = math.nan) -> NavCommand:
        """One cycle toward `target` (rad, odometric) at up to `v_demand` (m/s). The scan feeds VFH+'s
        grid even while held, so that a robot at rest still sees what moves in front of it."""
        steering = self.vfh.step(pose, ranges, angles, target, self.ramps.v)
        if not hold and steering.reason == "blocked":
            hold = "blocked"
        if hold:
            v, w = self.ramps.limit(0.0, 0.0)
            return NavCommand(v, w, steering.direction, math.nan, math.nan, hold, steering)
        h_e = wrap_pi(steering.direction - pose.heading)  # eq. 22, O_T already in the target
        v, w = self.ramps.limit(v_demand * max(math.cos(h_e), 0.0), self.ramps.gains.turn * h_e)
        return NavCommand(v, w, steering.direction, h_e, p_e, "", steering)

    def lead(self, o_s: float, o_t: float, o_d: float, hold: str, pose: Pose2,
             ranges: NDArray[np.float64] | None, angles: NDArray[np.float64] | None) -> NavCommand:
        """Test 3: the user's outputs; `pose` odometric (its heading is h_c up to T's constant)."""
        if not hold and not all(math.isfinite(x) for x in (o_s, o_t, o_d)):
            hold = "no_distance"
        if hold:
            return self.step(pose, ranges, angles, pose.heading, 0.0, hold)
        p_e = position_error(self.ramps.control.desired_distance, o_s, o_d)  # eq. 23
        return self.step(pose, ranges, angles, pose.heading + turn_demand(o_t), self.ramps.gains.speed * p_e,
                         p_e=p_e)

    def waypoint(self, bearing: float | None, world_from_odometric: Pose2, speed: float, pose: Pose2,
                 ranges: NDArray[np.float64] | None, angles: NDArray[np.float64] | None,
                 hold: str = "") -> NavCommand:
        """Test 2: the follower's bearing (rad, world; None once done: stop) at `speed`."""
        if bearing is None:
            return self.step(pose, ranges, angles, pose.heading, 0.0, hold or "done")
        return self.step(pose, ranges, angles, bearing - world_from_odometric.heading, speed, hold)
