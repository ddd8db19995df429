"""What an MTi's sensors and on-board filter make of the truth: noise, bias, scale, saturation,
quantisation, and an orientation estimate whose heading drifts.

Frames: the sensor frame S of the housing, and the global frame G = ENU (x east, y north, z up). The
orientation quaternion (w, x, y, z) rotates S vectors into G, as the MTi's q_GS does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

G = 9.81
EARTH_FIELD_G = np.array([0.0, 0.87, -0.49])  # normalised field in ENU (about 30 deg dip, as in Korea)

Vec = NDArray[np.float64]


@dataclass(frozen=True)
class ImuTruth:
    """What the harness says the housing feels: specific force and angular rate in S, orientation S->G."""

    specific_force: tuple[float, float, float]  # m/s^2; (0, 0, +9.81) at rest, level
    angular_rate: tuple[float, float, float]  # rad/s
    orientation: tuple[float, float, float, float]  # unit quaternion q_GS (w, x, y, z)


AT_REST = ImuTruth((0.0, 0.0, G), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))


@dataclass(frozen=True)
class ImuErrors:
    """Datasheet-class error figures of one MTi generation (1-sigma unless said)."""

    acc_noise_density: float  # m/s^2/sqrt(Hz)
    gyr_noise_density: float  # rad/s/sqrt(Hz)
    acc_bandwidth: float  # Hz: white noise is integrated over it
    gyr_bandwidth: float
    acc_bias: float  # m/s^2, turn-on
    gyr_bias: float  # rad/s, turn-on
    acc_bias_walk: float  # m/s^2/sqrt(s): bias instability as a random walk
    gyr_bias_walk: float  # rad/s/sqrt(s)
    scale_factor: float  # relative
    acc_range: float  # m/s^2
    gyr_range: float  # rad/s
    adc_bits: int  # quantisation over +-range
    mag_noise: float  # normalised units
    roll_pitch_noise: float  # rad: filter output noise on roll and pitch
    heading_drift: float  # rad/s: steady heading drift of the filter (magnetic disturbance indoors)
    heading_walk: float  # rad/sqrt(s)
    temperature: float  # deg C inside the housing


DEG = math.pi / 180.0
# First-generation MTi (MT0100P era): +-300 deg/s, +-5 g (the common 1.7 g/5 g builds), 16-bit ADC.
MTI_1G = ImuErrors(0.002, 0.05 * DEG, 30.0, 40.0, 0.02, 1.0 * DEG, 1e-4, 2e-4, 0.003, 50.0, 300 * DEG,
                   16, 0.005, 0.5 * DEG, 0.5 * DEG / 60.0, 0.05 * DEG, 30.0)
# MTi-300 class: +-450 deg/s, +-20 g, 10 deg/h in-run bias.
MTI_300 = ImuErrors(60e-6 * G, 0.01 * DEG, 375.0, 415.0, 0.05, 0.2 * DEG, 4e-5, 10 * DEG / 3600.0,
                    0.001, 20 * G, 450 * DEG, 16, 0.002, 0.2 * DEG, 0.2 * DEG / 60.0, 0.02 * DEG, 35.0)


@dataclass(frozen=True)
class ImuReading:
    acc: Vec  # calibrated, S, m/s^2
    gyr: Vec  # calibrated, S, rad/s
    mag: Vec  # S, normalised
    q: Vec  # filter estimate q_GS (w, x, y, z)
    temperature: float
    clipped: tuple[bool, ...]  # acc x y z, gyr x y z, mag x y z
    orientation_valid: bool


def _floats(v: Vec) -> list[float]:
    """The components as Python floats: the same doubles, and arithmetic on them costs a tenth of numpy
    scalars' (the MTi's sample builds a dozen quaternions and matrices)."""
    if isinstance(v, np.ndarray):
        floats: list[float] = v.tolist()
        return floats
    return [float(c) for c in v]


def quat_mul(a: Vec, b: Vec) -> Vec:
    w1, x1, y1, z1 = _floats(a)
    w2, x2, y2, z2 = _floats(b)
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def quat_to_matrix(q: Vec) -> Vec:
    w, x, y, z = _floats(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def axis_angle_quat(axis: Vec, angle: float) -> Vec:
    s = math.sin(angle / 2)
    return np.array([math.cos(angle / 2), *(s * c for c in _floats(axis))])


class ImuModel:
    """Stateful error model, stepped at the sample clock with the device time of each sample."""

    FILTER_CONVERGENCE = 0.5  # s after power-up before the orientation estimate is flagged valid

    def __init__(self, errors: ImuErrors, seed: int = 0) -> None:
        self.e = errors
        self.rng = np.random.default_rng(seed)
        r = self.rng
        self.acc_bias = r.normal(0.0, errors.acc_bias, 3)
        self.gyr_bias = r.normal(0.0, errors.gyr_bias, 3)
        self.acc_scale = 1.0 + r.normal(0.0, errors.scale_factor, 3)
        self.gyr_scale = 1.0 + r.normal(0.0, errors.scale_factor, 3)
        self.heading_error = 0.0
        self.t: float | None = None

    def _sensor(self, x: Vec, scale: Vec, bias: Vec, density: float, bw: float, rng: float
                ) -> tuple[Vec, list[bool]]:
        y = scale * x + bias + self.rng.normal(0.0, density * math.sqrt(bw), 3)
        lsb = 2.0 * rng / (1 << self.e.adc_bits)
        y = np.round(y.clip(-rng, rng) / lsb) * lsb
        return y, (np.abs(scale * x + bias) >= rng).tolist()

    def sample(self, t: float, truth: ImuTruth) -> ImuReading:
        e = self.e
        dt = 0.0 if self.t is None else max(0.0, t - self.t)
        self.t = t
        if dt:
            sq = math.sqrt(dt)
            self.acc_bias += self.rng.normal(0.0, e.acc_bias_walk * sq, 3)
            self.gyr_bias += self.rng.normal(0.0, e.gyr_bias_walk * sq, 3)
            self.heading_error += e.heading_drift * dt + self.rng.normal(0.0, e.heading_walk * sq)
        q_true = np.asarray(truth.orientation, float)
        q_true = q_true / np.linalg.norm(q_true)
        acc, acc_clip = self._sensor(np.asarray(truth.specific_force, float), self.acc_scale, self.acc_bias,
                                     e.acc_noise_density, e.acc_bandwidth, e.acc_range)
        gyr, gyr_clip = self._sensor(np.asarray(truth.angular_rate, float), self.gyr_scale, self.gyr_bias,
                                     e.gyr_noise_density, e.gyr_bandwidth, e.gyr_range)
        mag = quat_to_matrix(q_true).T @ EARTH_FIELD_G + self.rng.normal(0.0, e.mag_noise, 3)
        # Filter estimate: a heading error about global z, then roll/pitch noise about global x, y.
        tilt = self.rng.normal(0.0, e.roll_pitch_noise, 2)
        err = quat_mul(axis_angle_quat(np.array([0.0, 0.0, 1.0]), self.heading_error),
                       quat_mul(axis_angle_quat(np.array([1.0, 0.0, 0.0]), tilt[0]),
                                axis_angle_quat(np.array([0.0, 1.0, 0.0]), tilt[1])))
        q = quat_mul(err, q_true)
        q = q / np.linalg.norm(q)
        if q[0] < 0:
            q = -q
        return ImuReading(acc, gyr, mag, q, e.temperature + self.rng.normal(0.0, 0.05),
                          (*acc_clip, *gyr_clip, False, False, False), t >= self.FILTER_CONVERGENCE)
