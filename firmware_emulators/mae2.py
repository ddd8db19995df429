"""A US Digital MAE2 12-bit PWM absolute encoder: the waveform it puts on its output pin.

No MAE2 datasheet was found; its timing is taken from the MAE3 12-bit PWM figures (reference notes):
t_on = (p+1)/k us and t_off = (4097-p)/k us for p = 0..4094, p = 4095 sent as t_on = 4097/k, t_off = 1/k,
k the oscillator factor (0.9..1.1 over temperature); transition noise 0.03 deg RMS; accuracy within
0.5 deg (modelled as a fixed first and second harmonic error of the magnet's angle).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

RESOLUTION = 4096
US = 1e-6
TRANSITION_NOISE = math.radians(0.03)
ACCURACY = math.radians(0.5)
NOISE_BLOCK = 256  # transition-noise draws per call of the generator


def pwm_times(p: int, k: float) -> tuple[float, float]:
    """(t_on, t_off) in seconds for position p, oscillator factor k."""
    if not 0 <= p < RESOLUTION:
        raise ValueError(f"position {p} outside 0..4095")
    if p == RESOLUTION - 1:
        return 4097 * US / k, 1 * US / k
    return (p + 1) * US / k, (4097 - p) * US / k


class Period(NamedTuple):
    """One PWM period (a tuple: the board makes eight of them every 4 ms)."""

    rise: float  # s, harness time of the rising edge
    t_on: float  # s
    t_off: float  # s
    position: int
    end: float  # s, rise + t_on + t_off: the next rising edge


def period(rise: float, t_on: float, t_off: float, position: int) -> Period:
    return Period(rise, t_on, t_off, position, rise + t_on + t_off)


class Mae2:
    """Free-running PWM: each period begins with a rising edge and carries the position sampled then."""

    def __init__(self, k: float, phase: float, rng: np.random.Generator) -> None:
        self.k = k
        self.rng = rng
        self.harmonics = (rng.uniform(0, 0.6) * ACCURACY, rng.uniform(0, 2 * math.pi),
                          rng.uniform(0, 0.4) * ACCURACY, rng.uniform(0, 2 * math.pi))
        self._next_rise = phase
        self._current: Period | None = None
        self._noise: list[float] = []  # transition noise, drawn from the rng in blocks
        self._drawn = 0
        self.powered = True  # False: the wire is cut, no edges reach the board

    def position(self, angle: float) -> int:
        a1, p1, a2, p2 = self.harmonics
        sensed = angle + a1 * math.sin(angle + p1) + a2 * math.sin(2 * angle + p2)
        if self._drawn == len(self._noise):
            self._noise, self._drawn = self.rng.normal(0.0, TRANSITION_NOISE, NOISE_BLOCK).tolist(), 0
        sensed += self._noise[self._drawn]
        self._drawn += 1
        return math.floor(sensed % (2 * math.pi) / (2 * math.pi) * RESOLUTION) % RESOLUTION

    def advance(self, t: float, angle: float) -> list[Period]:
        """The periods that completed by time t; one that begins by t samples `angle` at its start."""
        done: list[Period] = []
        while True:
            current = self._current
            if current is None:
                if self._next_rise > t:
                    return done
                p = self.position(angle)
                current = self._current = period(self._next_rise, *pwm_times(p, self.k), p)
            if current.end > t:
                return done
            if self.powered:
                done.append(current)
            self._next_rise = current.end
            self._current = None
