"""Timestamp-ordered fusion front end: IMU (100 Hz) and linkage encoder (250 Hz) samples -> the hand EKF.

Time comes only from the samples' timestamps (one time base, seconds). Samples wait `reorder_window`
seconds behind the newest timestamp seen, then run in timestamp order; a sample older than the filter's
time is dropped and counted as late, a repeated (stream, timestamp) as a duplicate.
A sample with a non-finite value is dropped and counted as malformed.
A missing stream degrades the filter and is reported in `Health.mode`:
- "fused": both streams fresh;
- "update_only": no IMU, the prediction between linkage samples assumes no acceleration and no rotation;
- "prediction_only": no linkage, IMU dead reckoning for at most `max_coast` s, then no estimate (the
  filter restarts from the linkage when it returns);
- "none": neither.
The base frame is the robot's and turns with it: the gyro measures the hand's rotation in the world, the
linkage its rotation relative to the base. The base's own rate enters the prediction (`base_rate`):
- "linkage" (default): at each linkage sample, the gyro's rate in the base frame minus the linkage's
  relative rate, R w_gyro - J_w qdot (all three axes; needs no wheel grip);
- "odometry": the robot's yaw rate from wheel odometry (`add_base_rate`; wrong when a wheel slips);
- "none": the base frame taken as inertial, as the paper does: a turn of the robot reads as a turn of the
  hand. Measured: docs/core-math.md.
"""

from __future__ import annotations

import heapq
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

from core.description import RobotDescription, wrap_pi
from core.ekf import HandEkf, Mode
from core.kinematics import Chain, linkage_twist
from core.rotations import Vec3, matrix_to_quat, quat_to_matrix

IMU, ENCODERS, BASE = 0, 1, 2
BaseRate = Literal["linkage", "odometry", "none"]


@dataclass
class Health:
    mode: str = "none"
    imu_samples: int = 0
    encoder_samples: int = 0
    base_samples: int = 0
    late: int = 0
    duplicates: int = 0
    malformed: int = 0  # samples with non-finite values, dropped
    rejected_updates: int = 0  # innovation covariance not positive definite


@dataclass(frozen=True)
class HandEstimate:
    t: float
    position: Vec3  # base frame (m)
    velocity: Vec3  # body frame (m/s)
    quaternion: tuple[float, float, float, float]  # body -> base
    mode: str


@dataclass(order=True)
class _Sample:
    t: float
    stream: int  # equal timestamps: the IMU first, so the order never depends on arrival
    seq: int
    data: tuple[tuple[float, ...], tuple[float, ...]] = field(compare=False)


class HandFusion:
    def __init__(self, desc: RobotDescription, mode: Mode = "discrete", *, reorder_window: float = 0.02,
                 imu_timeout: float = 0.05, encoder_timeout: float = 0.05, max_coast: float = 0.25,
                 rate_window: float = 0.02, base_timeout: float = 0.1,
                 base_rate: BaseRate = "linkage") -> None:
        self.chain = Chain.from_linkage(desc.linkage)
        self.ekf = HandEkf(desc.ekf, desc.imu_rate_hz, mode)
        self.reorder_window = reorder_window
        self.imu_timeout = imu_timeout
        self.encoder_timeout = encoder_timeout
        self.max_coast = max_coast
        self.rate_window = rate_window
        self.base_timeout = base_timeout
        self.base_rate = base_rate
        self.health = Health()
        self._heap: list[_Sample] = []
        self._pending: set[tuple[int, float]] = set()
        self._seq = 0
        self._newest = -math.inf
        self._t = -math.inf  # the filter's time
        self._last = [-math.inf, -math.inf, -math.inf]  # last processed timestamp per stream
        self._base = (0.0, 0.0, 0.0)  # the base's own rate (rad/s, base frame), held
        self._base_t = -math.inf  # when _base was measured
        self._imu: tuple[tuple[float, ...], tuple[float, ...]] | None = None
        self._joints: deque[tuple[float, tuple[float, ...]]] = deque()
        self.initialised = False

    # -- input -----------------------------------------------------------------------------------------
    def add_imu(self, t: float, specific_force: Sequence[float], rate: Sequence[float]) -> None:
        """An IMU sample: specific force (m/s^2) and angular rate (rad/s) in the handle frame."""
        self._add(IMU, t, (tuple(map(float, specific_force)), tuple(map(float, rate))))

    def add_joints(self, t: float, angles: Sequence[float]) -> None:
        """A linkage sample: the 8 joint angles (rad, from DhJoint.theta_from_raw)."""
        if len(angles) != self.chain.n:
            raise ValueError(f"expected {self.chain.n} joint angles, got {len(angles)}")
        self._add(ENCODERS, t, (tuple(map(float, angles)), ()))

    def add_base_rate(self, t: float, yaw_rate: float) -> None:
        """The robot's own yaw rate (rad/s, about the base's z), from wheel odometry, used with
        base_rate="odometry" (counted always). Held until the next; none for `base_timeout` s counts as a
        base at rest (the paper's assumption)."""
        self._add(BASE, t, ((float(yaw_rate),), ()))

    def _add(self, stream: int, t: float, data: tuple[tuple[float, ...], tuple[float, ...]]) -> None:
        if not all(math.isfinite(v) for part in data for v in part):
            self.health.malformed += 1
            return
        key = (stream, t)
        if key in self._pending or t == self._last[stream]:
            self.health.duplicates += 1
            return
        if t < self._t or not math.isfinite(t):
            self.health.late += 1
            return
        self._pending.add(key)
        self._seq += 1
        heapq.heappush(self._heap, _Sample(t, stream, self._seq, data))
        self._newest = max(self._newest, t)
        self._run(self._newest - self.reorder_window)

    def flush(self) -> None:
        """Process every waiting sample (end of a recording)."""
        self._run(math.inf)

    def _run(self, until: float) -> None:
        while self._heap and self._heap[0].t <= until:
            s = heapq.heappop(self._heap)
            self._pending.discard((s.stream, s.t))
            self._last[s.stream] = s.t
            if s.stream == IMU:
                self._on_imu(s.t, s.data)
            elif s.stream == BASE:
                self.health.base_samples += 1
                if self.base_rate == "odometry":
                    self._base, self._base_t = (0.0, 0.0, s.data[0][0]), s.t
            else:
                self._on_joints(s.t, s.data[0])

    # -- processing ------------------------------------------------------------------------------------
    def _predict_to(self, t: float, imu: tuple[tuple[float, ...], tuple[float, ...]] | None) -> None:
        """Propagate to t with an IMU sample, or over a gap (none fresh) assuming no acceleration and no
        rotation: the specific force then cancels gravity."""
        dt = t - self._t
        if imu is not None and dt <= self.imu_timeout:
            self.ekf.predict(imu[0], imu[1], dt, self.base_omega)
        else:  # the hand at rest relative to the base: no base rate either
            R = quat_to_matrix(self.ekf.quaternion)
            g = self.ekf.gz
            self.ekf.predict((-R[6] * g, -R[7] * g, -R[8] * g), (0.0, 0.0, 0.0), dt)
        self._t = t

    def _on_imu(self, t: float, data: tuple[tuple[float, ...], tuple[float, ...]]) -> None:
        self.health.imu_samples += 1
        if self.initialised:
            self._predict_to(t, data)
        self._imu = data

    def _joint_rates(self, t: float, q: tuple[float, ...]) -> list[float]:
        hist = self._joints
        if hist and t - hist[-1][0] > self.encoder_timeout:
            hist.clear()  # a gap: do not difference across it
        hist.append((t, q))
        while len(hist) > 2 and t - hist[1][0] >= self.rate_window:
            hist.popleft()
        t0, q0 = hist[0]
        if t - t0 <= 0.0:
            return [0.0] * len(q)
        return [wrap_pi(a - b) / (t - t0) for a, b in zip(q, q0, strict=True)]

    def _on_joints(self, t: float, q: tuple[float, ...]) -> None:
        self.health.encoder_samples += 1
        coasted_out = bool(self._joints) and t - self._joints[-1][0] > self.max_coast
        pose, vb, w_rel = linkage_twist(self.chain, q, self._joint_rates(t, q))
        quat = matrix_to_quat(pose.R)
        fresh = self._imu is not None and t - self._last[IMU] <= self.imu_timeout
        if self.base_rate == "linkage" and fresh and self._imu is not None:
            # the base's rate = the hand's in the world (gyro, to the base frame by the measured R) minus the
            # hand's relative to the base; the gyro's bias cancels out of the attitude's propagation
            R, w = pose.R, self._imu[1]
            self._base = (R[0] * w[0] + R[1] * w[1] + R[2] * w[2] - w_rel[0],
                          R[3] * w[0] + R[4] * w[1] + R[5] * w[2] - w_rel[1],
                          R[6] * w[0] + R[7] * w[1] + R[8] * w[2] - w_rel[2])
            self._base_t = t
        if not self.initialised or coasted_out:  # x_0 of eq. 10, again after a long loss of the linkage
            self.ekf.initialise(pose.p, quat, vb)
            self.initialised = True
            self._t = t
            return
        self._predict_to(t, self._imu if fresh else None)  # holds the last IMU sample
        if self.ekf.update(pose.p, vb, quat) < 0.0:
            self.health.rejected_updates += 1

    # -- output ----------------------------------------------------------------------------------------
    @property
    def base_omega(self) -> Vec3:
        """The base's own rate the prediction holds (rad/s, base frame; zero once older than base_timeout)."""
        return self._base if self._t - self._base_t <= self.base_timeout else (0.0, 0.0, 0.0)

    def estimate(self) -> HandEstimate | None:
        """The latest hand estimate, or None before the first linkage sample or after `max_coast` without one.
        Freshness is judged against the newest sensor timestamp seen."""
        now = self._newest
        imu_ok = now - self._last[IMU] <= self.imu_timeout
        enc_ok = now - self._last[ENCODERS] <= self.encoder_timeout
        mode = ("fused" if imu_ok else "update_only") if enc_ok else ("prediction_only" if imu_ok else "none")
        self.health.mode = mode
        if not self.initialised or now - self._last[ENCODERS] > self.max_coast:
            return None
        x = self.ekf.x
        return HandEstimate(self._t, (float(x[0]), float(x[1]), float(x[2])),
                            (float(x[3]), float(x[4]), float(x[5])),
                            (float(x[6]), float(x[7]), float(x[8]), float(x[9])), mode)
