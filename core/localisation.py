"""The robot's pose in the landmark map: StarGazer fixes fused with wheel odometry between them.

What is estimated is the transform T = (x, y, heading) from the odometric frame (WheelOdometry's, smooth)
to the world (the landmark map): pose_world = T ∘ pose_odometric. A Kalman filter on T (docs/navigation.md):
- prediction: T is constant, its uncertainty grows with the distance driven and the angle turned (the
  odometry's drift, applied about the robot's position, where it happens);
- a fix updates T at the odometric pose of the fix's own time (interpolated from a short history), so
  the fix's age (up to a cycle and the StarGazer's transport) is no error;
- gate: a fix whose innovation has a Mahalanobis distance above `gate` is rejected (a misread id, a
  landmark hung far from its map position). Rejected fixes that agree with each other for `confirm`
  fixes in a row mean the map is right and the estimate is not (a kidnapped robot, slipped wheels):
  T is re-set from the newest of them ("relocated").
A landmark change moves the fix by the landmarks' alignment error (Figure 13's cut track); `fix_sigma`
covers that error, so the filter blends such a jump in over several fixes instead of stepping.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from core.config import Section
from core.description import wrap_pi
from core.odometry import Pose2


@dataclass(frozen=True)
class LocalisationParams:
    fix_sigma_xy: float  # m, 1 sigma of a fix's position: the landmarks' alignment error and noise
    fix_sigma_heading: float  # rad, 1 sigma of a fix's heading
    drift_xy: float  # m per sqrt(m driven): the odometry's position random walk
    drift_heading: float  # rad per sqrt(m driven + rad turned): its heading random walk
    gate: float  # Mahalanobis distance squared (3 degrees of freedom) above which a fix is rejected
    confirm: int  # rejected fixes in a row that agree with each other -> relocate
    history: float  # s of odometric poses kept to place a late fix

    @classmethod
    def from_section(cls, sec: Section) -> LocalisationParams:
        p = cls(sec.number("fix_sigma_xy", min=1e-4, max=10.0),  # m: within a room
                math.radians(sec.number("fix_sigma_heading_deg", min=1e-3, max=180.0)),
                sec.number("drift_xy", min=0.0, max=10.0),
                math.radians(sec.number("drift_heading_deg", min=0.0, max=180.0)),
                sec.number("gate", min=1.0, max=1e6),  # chi-square: 1e6 accepts any fix
                sec.integer("confirm", min=1, max=1000),
                sec.number("history", min=0.0, max=60.0))  # s of odometry in memory
        sec.finish()
        return p


@dataclass(frozen=True)
class Fix:
    t: float  # s, core time
    x: float  # m, world
    y: float
    heading: float  # rad


def _angle_lerp(a: float, b: float, f: float) -> float:
    return wrap_pi(a + f * wrap_pi(b - a))


class Localiser:
    def __init__(self, params: LocalisationParams) -> None:
        self.params = params
        self.R = np.diag([params.fix_sigma_xy ** 2, params.fix_sigma_xy ** 2, params.fix_sigma_heading ** 2])
        self.T: NDArray[np.float64] | None = None  # (x, y, heading): odometric frame -> world
        self.P = np.zeros((3, 3))
        self._history: deque[tuple[float, Pose2, float]] = deque()  # (t, odometric pose, distance)
        self._candidates: list[NDArray[np.float64]] = []  # T implied by each rejected fix in a row
        self.accepted = self.rejected = self.relocated = 0

    @property
    def ready(self) -> bool:
        return self.T is not None

    def transform(self) -> Pose2:
        """T as a pose: the odometric frame's origin and axes in the world."""
        return self.pose(Pose2(0.0, 0.0, 0.0))

    def pose(self, odometric: Pose2) -> Pose2:
        """The world pose of an odometric pose."""
        if self.T is None:
            raise RuntimeError("no StarGazer fix yet")
        return _apply(self.T, odometric)

    def predict(self, t: float, odometric: Pose2, distance: float) -> None:
        """The odometry at core time t (`distance`: WheelOdometry.distance, m driven so far)."""
        if self._history:
            _, last, last_d = self._history[-1]
            if self.T is not None:
                driven = max(distance - last_d, 0.0)
                self._grow(odometric, driven + abs(wrap_pi(odometric.heading - last.heading)), driven)
        self._history.append((t, odometric, distance))
        while len(self._history) > 2 and self._history[1][0] < t - self.params.history:
            self._history.popleft()

    def _grow(self, odometric: Pose2, motion: float, driven: float) -> None:
        assert self.T is not None
        w = self.pose(odometric)  # the drift happens at the robot: rotate T about its world position
        g = np.array([[1.0, 0.0, -(self.T[1] - w.y)], [0.0, 1.0, self.T[0] - w.x], [0.0, 0.0, 1.0]])
        q = np.diag([self.params.drift_xy ** 2 * driven, self.params.drift_xy ** 2 * driven,
                     self.params.drift_heading ** 2 * motion])
        self.P = self.P + g @ q @ g.T

    def odometric_at(self, t: float) -> Pose2:
        """The odometric pose at core time t, interpolated (clamped to the history kept)."""
        if not self._history:
            raise RuntimeError("no odometry yet")
        h = self._history
        if t <= h[0][0]:
            return h[0][1]
        for (t0, p0, _), (t1, p1, _) in zip(h, list(h)[1:], strict=False):
            if t <= t1:
                f = (t - t0) / (t1 - t0) if t1 > t0 else 1.0
                return Pose2(p0.x + f * (p1.x - p0.x), p0.y + f * (p1.y - p0.y),
                             _angle_lerp(p0.heading, p1.heading, f))
        return h[-1][1]

    def fix(self, fix: Fix) -> str:
        """Fuse one fix: "initial", "accepted", "rejected" or "relocated"."""
        o = self.odometric_at(fix.t)
        z = np.array([fix.x, fix.y, fix.heading])
        implied = _implied(z, o)
        if self.T is None:
            self._reset(implied, o)
            return "initial"
        H = _jacobian(float(self.T[2]), o)
        predicted = self.pose(o)
        nu = np.array([fix.x - predicted.x, fix.y - predicted.y, wrap_pi(fix.heading - predicted.heading)])
        S = H @ self.P @ H.T + self.R
        if float(nu @ np.linalg.solve(S, nu)) <= self.params.gate:
            K = self.P @ H.T @ np.linalg.inv(S)
            self.T = self.T + K @ nu
            self.T[2] = wrap_pi(float(self.T[2]))
            self.P = (np.eye(3) - K @ H) @ self.P
            self.P = (self.P + self.P.T) / 2.0
            self._candidates.clear()
            self.accepted += 1
            return "accepted"
        self.rejected += 1
        if self._candidates and not self._agree(self._candidates[-1], implied, o):
            self._candidates.clear()
        self._candidates.append(implied)
        if len(self._candidates) >= self.params.confirm:
            self._reset(implied, o)
            self.relocated += 1
            return "relocated"
        return "rejected"

    def _agree(self, a: NDArray[np.float64], b: NDArray[np.float64], o: Pose2) -> bool:
        """Two implied transforms put the robot (at odometric pose o) where two fixes could both be."""
        pa, pb = _apply(a, o), _apply(b, o)
        d = np.array([pa.x - pb.x, pa.y - pb.y, wrap_pi(pa.heading - pb.heading)])
        return float(d @ np.linalg.solve(2.0 * self.R, d)) <= self.params.gate

    def _reset(self, implied: NDArray[np.float64], o: Pose2) -> None:
        self.T = implied
        # T's covariance that gives the robot's pose exactly the fix's (H^-1 R H^-T)
        Hinv = np.linalg.inv(_jacobian(float(implied[2]), o))
        self.P = Hinv @ self.R @ Hinv.T
        self._candidates.clear()


def _jacobian(heading: float, o: Pose2) -> NDArray[np.float64]:
    """d(T ∘ o)/dT: how the world pose of odometric pose o moves with T."""
    c, s = math.cos(heading), math.sin(heading)
    return np.array([[1.0, 0.0, -s * o.x - c * o.y], [0.0, 1.0, c * o.x - s * o.y], [0.0, 0.0, 1.0]])


def _apply(T: NDArray[np.float64], o: Pose2) -> Pose2:
    return Pose2(float(T[0]), float(T[1]), float(T[2])).compose(o)


def _implied(z: NDArray[np.float64], o: Pose2) -> NDArray[np.float64]:
    """The transform that puts odometric pose o at world pose z."""
    th = wrap_pi(float(z[2]) - o.heading)
    c, s = math.cos(th), math.sin(th)
    return np.array([z[0] - (c * o.x - s * o.y), z[1] - (s * o.x + c * o.y), th])
