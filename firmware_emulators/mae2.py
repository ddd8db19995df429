"""A US Digital MAE2 12-bit PWM absolute encoder: the waveform it puts on its output pin.

No MAE2 datasheet was found; its timing is taken from the MAE3 12-bit PWM figures (reference notes):
t_on = (p+1)/k us and t_off = (4097-p)/k us for p = 0..4094, p = 4095 sent as t_on = 4097/k, t_off = 1/k,
k the oscillator factor (0.9..1.1 over temperature); transition noise 0.03 deg RMS; accuracy within
0.5 deg (modelled as a fixed first and second harmonic error of the magnet's angle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

RESOLUTION = 4096
US = 1e-6
TRANSITION_NOISE = math.radians(0.03)
ACCURACY = math.radians(0.5)


def pwm_times(p: int, k: float) -> tuple[float, float]:
    """(t_on, t_off) in seconds for position p, oscillator factor k."""
    if not 0 <= p < RESOLUTION:
        raise ValueError(f"position {p} outside 0..4095")
    if p == RESOLUTION - 1:
        return 4097 * US / k, 1 * US / k
    return (p + 1) * US / k, (4097 - p) * US / k


@dataclass(frozen=True)
class Period:
    rise: float  # s, harness time of the rising edge
    t_on: float  # s
    t_off: float  # s
    position: int

    @property
    def end(self) -> float:
        return self.rise + self.t_on + self.t_off


class Mae2:
    """Free-running PWM: each period begins with a rising edge and carries the position sampled then."""

    def __init__(self, k: float, phase: float, rng: np.random.Generator) -> None:
        self.k = k
        self.rng = rng
        self.harmonics = (rng.uniform(0, 0.6) * ACCURACY, rng.uniform(0, 2 * math.pi),
                          rng.uniform(0, 0.4) * ACCURACY, rng.uniform(0, 2 * math.pi))
        self._next_rise = phase
        self._current: Period | None = None
        self.powered = True  # False: the wire is cut, no edges reach the board

    def position(self, angle: float) -> int:
        a1, p1, a2, p2 = self.harmonics
        sensed = angle + a1 * math.sin(angle + p1) + a2 * math.sin(2 * angle + p2)
        sensed += self.rng.normal(0.0, TRANSITION_NOISE)
        return math.floor(sensed % (2 * math.pi) / (2 * math.pi) * RESOLUTION) % RESOLUTION

    def advance(self, t: float, angle: float) -> list[Period]:
        """The periods that completed by time t; one that begins by t samples `angle` at its start."""
        done: list[Period] = []
        while True:
            if self._current is None:
                if self._next_rise > t:
                    return done
                p = self.position(angle)
                self._current = Period(self._next_rise, *pwm_times(p, self.k), p)
            if self._current.end > t:
                return done
            if self.powered:
                done.append(self._current)
            self._next_rise = self._current.end
            self._current = None
