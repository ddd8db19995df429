"""Servo motor + gearbox + wheel: a PI velocity loop with torque/current limits, stepped at a fixed rate.

Sign convention: positive motor velocity turns the wheel forward. `load_torque` is the torque the world
applies to the wheel (N m, positive along positive rotation); the model gives wheel speed and the
torque the motor delivers at the wheel. Decision: a lossless gearbox (no efficiency figure is known).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

TICK = 0.001  # s: the drive's velocity-loop period


@dataclass(frozen=True)
class MotorParams:
    """Defaults: a 400 W AC servo (HF-KP43 class) through a 10:1 gearbox to a 13-inch wheel."""

    rated_power: float = 400.0  # W
    rated_torque: float = 1.3  # N m
    peak_torque: float = 4.5  # N m
    rated_current: float = 2.6  # A (torque constant 0.5 N m/A)
    max_speed_rpm: float = 4500.0
    encoder_counts: int = 262144  # per motor revolution
    gear_ratio: float = 10.0
    inertia: float = 2.7e-4  # kg m^2 at the motor: rotor 0.67e-4 plus the wheel's 0.02 / 10^2
    viscous: float = 2e-4  # N m s/rad at the motor
    bandwidth_hz: float = 40.0  # velocity loop
    brake_torque: float = 1.3  # N m at the motor: the holding brake's static friction (HF-KP43B class)

    @functools.cached_property  # read several times per velocity-loop tick
    def counts_per_rad(self) -> float:
        return self.encoder_counts / (2.0 * math.pi)


class MotorModel:
    def __init__(self, p: MotorParams) -> None:
        self.p = p
        self.omega = 0.0  # motor rad/s
        self.angle = 0.0  # motor rad
        self.torque = 0.0  # motor N m (electromagnetic)
        self.demand = 0.0  # velocity demand after ramps, motor rad/s
        self.load_torque = 0.0  # at the wheel
        self.limited = False  # torque at its limit this tick
        self._integral = 0.0
        wc = 2.0 * math.pi * p.bandwidth_hz
        self._kp = p.inertia * wc
        self._ki = self._kp * wc / 4.0

    def step(self, enabled: bool, demand: float, torque_limit: float) -> None:
        """One TICK. `demand` in motor rad/s, `torque_limit` in N m (already min of 0x6072, 0x6073)."""
        p = self.p
        self.demand = demand
        if enabled:
            err = demand - self.omega
            unclamped = self._kp * err + self._integral + self._ki * err * TICK
            self.torque = max(-torque_limit, min(torque_limit, unclamped))
            self.limited = self.torque != unclamped
            if not self.limited:  # anti-windup: integrate only while unsaturated
                self._integral += self._ki * err * TICK
        else:
            self.torque, self.limited, self._integral = 0.0, False, 0.0
        accel = (self.torque + self.load_torque / p.gear_ratio - p.viscous * self.omega) / p.inertia
        self.omega += accel * TICK
        self.angle += self.omega * TICK

    # --- truth for the world ---------------------------------------------------------------------------
    @property
    def wheel_speed(self) -> float:
        """rad/s at the wheel."""
        return self.omega / self.p.gear_ratio

    @property
    def wheel_torque(self) -> float:
        """N m the drive applies to the wheel."""
        return self.torque * self.p.gear_ratio

    @property
    def current(self) -> float:
        return self.torque / self.p.rated_torque * self.p.rated_current
