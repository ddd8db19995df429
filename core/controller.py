"""The lead controller of eq. 22-23: the lead's outputs -> forward speed v and yaw rate ω, within limits.

p_e = (p_d + O_S) - O_D (eq. 23) and h_e = (h_vfh + O_T') - h_c (eq. 22). Decisions:
- Without obstacles h_vfh := h_c: h_e = O_T', the user's turn command steers relative to the current
  heading (a yaw-rate demand), and the StarGazer's h_c is not needed. The core runs eq. 22 with VFH+
  (core/lead_vfh.py, which equals `step` in free space and uses these ramps); `step` is that reference.
- Sign: eq. 20's O_T = θ_H - π/2 is positive for a hand moved to the user's right; the user faces the
  robot's travel, so that is the robot's right, a clockwise turn: O_T' = -O_T against the CCW-positive yaw.
- v = K_v p_e and ω = K_h h_e, then limited: 0 <= v <= max_speed (decision: never backwards, since the
  user walks right behind the robot), |ω| <= max_turn_rate, and their changes per cycle by max_accel and
  max_turn_accel, all from the description's [control].
- Whenever motion is forbidden (an output reason such as grip_lost or not_started, a lost stream, a
  drive fault) the demand is (0, 0) and the robot decelerates at the same limits: a controlled stop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from core.description import Control


@dataclass(frozen=True)
class Gains:
    speed: float  # K_v, 1/s: m/s of forward speed per metre of distance error
    turn: float  # K_h, 1/s: rad/s of yaw rate per radian of heading error


@dataclass(frozen=True)
class Command:
    v: float  # m/s, forward
    omega: float  # rad/s, counter-clockwise
    p_e: float  # m, eq. 23 (NaN while motion is forbidden)
    h_e: float  # rad, eq. 22 (NaN while motion is forbidden)
    hold: str  # why motion is forbidden, "" while the controller follows the user


def position_error(desired_distance: float, o_s: float, o_d: float) -> float:
    """p_e of eq. 23, m: positive when the user is nearer than p_d + O_S (the robot should speed up)."""
    return (desired_distance + o_s) - o_d


def turn_demand(o_t: float) -> float:
    """O_T' in the robot's CCW-positive yaw: a hand to the user's right (O_T > 0) turns the robot right."""
    return -o_t


class LeadController:
    def __init__(self, control: Control, gains: Gains) -> None:
        self.control = control
        self.gains = gains
        self.dt = 1.0 / control.rate_hz
        self.v = 0.0
        self.omega = 0.0

    def limit(self, v_demand: float, w_demand: float) -> tuple[float, float]:
        """The next (v, ω) toward a demand, within [control]'s speed and acceleration limits."""
        c, dt = self.control, self.dt
        v_demand = min(max(v_demand, 0.0), c.max_speed)
        w_demand = min(max(w_demand, -c.max_turn_rate), c.max_turn_rate)
        dv, dw = c.max_accel * dt, c.max_turn_accel * dt
        self.v = min(max(v_demand, self.v - dv), self.v + dv)
        self.omega = min(max(w_demand, self.omega - dw), self.omega + dw)
        return self.v, self.omega

    def step(self, o_s: float, o_t: float, o_d: float, hold: str) -> Command:
        """One control cycle. `hold` non-empty (or non-finite outputs) forbids motion: decelerate to zero."""
        if not hold and not all(math.isfinite(x) for x in (o_s, o_t, o_d)):
            hold = "no_distance"
        if hold:
            v, w = self.limit(0.0, 0.0)
            return Command(v, w, math.nan, math.nan, hold)
        p_e = position_error(self.control.desired_distance, o_s, o_d)  # eq. 23
        h_e = turn_demand(o_t)  # eq. 22 with h_vfh := h_c
        v, w = self.limit(self.gains.speed * p_e, self.gains.turn * h_e)
        return Command(v, w, p_e, h_e, "")

    def halt(self) -> None:
        """The drives were stopped outside the controller (a fault): restart the ramps from rest."""
        self.v = self.omega = 0.0
