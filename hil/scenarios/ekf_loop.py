"""The hand EKF in the real loop: the walk scenario on the rough floor, through the sensors' models, into
the core's fusion in four variants, against the world's truth of the handle in the lead's base frame.

The world runs the walk (hil.scenarios.walk: the user follows, the robot is driven at the walk's scripted
(v, omega) by its wheel-speed loop, in process). At their own clocks, from the latest physics step:
- the eight joints through each encoder's MAE2 model (accuracy harmonics, transition noise, 4096
  counts) and the driver's count -> angle (core.drivers.encoder_board.raw_angle);
- the IMU truth through the MTi's error model (firmware_emulators.imu_model: noise, bias, scale, ADC);
- the wheel speeds in the drives' velocity unit (core.drives.WheelGeometry), as DriveStatus has them.
Variants: the linkage's FK alone, the EKF as the paper does it, the discrete EKF with the base taken as
inertial, fed the robot's yaw rate from the wheel speeds (HandFusion.add_base_rate), and with the base's
rate from the gyro minus the linkage's relative rate (the core's default).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from core.description import RobotDescription
from core.drivers.encoder_board import raw_angle
from core.drives import WheelGeometry
from core.fusion import HandFusion
from core.kinematics import Chain, fk
from core.rotations import matrix_to_quat, quat_log, quat_mul
from firmware_emulators.imu_model import MTI_1G, ImuModel
from firmware_emulators.mae2 import Mae2
from hil.devices.mti import imu_truth
from hil.scenarios import walk
from pybullet_world.policy import GoalSeekingPolicy
from pybullet_world.robot import WheelSpeedServo
from pybullet_world.world import World

FloatArray = NDArray[np.float64]

DURATION = 11.0  # s: the walk's straight start, its 90 deg arc (4-8.5 s), and straight on
TICK_HZ = 50.0  # the core's control rate: estimates are read there
STRAIGHT = ((2.5, walk.ARC_START), (walk.ARC_START + walk.ARC_TIME + 1.0, DURATION))  # at speed, no arc
TURN = (walk.ARC_START, walk.ARC_START + walk.ARC_TIME)
HIGH_PASS = 0.2  # s: jitter is the error minus its centred moving average over this window (above ~5 Hz)
VARIANTS = ("linkage FK", "EKF paper", "EKF discrete", "EKF discrete + odometry",
            "EKF discrete + gyro-linkage")
IMU, ENCODERS, ODOMETRY = 0, 1, 2


@dataclass
class Recording:
    """The sensor samples (time order) and the truth at every physics step."""

    samples: list[tuple[float, int, tuple[float, ...]]] = field(default_factory=list)
    t: list[float] = field(default_factory=list)
    position: list[FloatArray] = field(default_factory=list)  # handle in the base frame (m)
    rotation: list[FloatArray] = field(default_factory=list)  # handle -> base
    yaw_rate: list[float] = field(default_factory=list)  # the base's, about its own z (rad/s)

    def at(self, t: float) -> int:
        """Index of the physics step whose state a sample stamped t was taken from."""
        return max(0, int(np.searchsorted(self.t, t, "right")) - 1)


def _tick(clock: list[float], period: float, t: float) -> list[float]:
    """The sensor clock's ticks up to t (clock[0] is the next one)."""
    out = []
    while clock[0] <= t:
        out.append(clock[0])
        clock[0] += period
    return out


def record(desc: RobotDescription, seed: int = 1, duration: float = DURATION, floor: str = "rough",
           pace: float = 0.6) -> Recording:
    rng = np.random.default_rng(seed)
    joints = desc.linkage.joints
    mae2 = [Mae2(rng.uniform(0.9, 1.1), 0.0, rng) for _ in joints]
    mti = ImuModel(MTI_1G, seed)
    geometry = WheelGeometry.from_description(desc)
    rec = Recording()
    enc_clock, imu_clock, odo_clock = [0.0], [float(rng.uniform(0.0, 0.01))], [float(rng.uniform(0.0, 0.02))]
    with World(desc, floor=floor, seed=seed, policy=GoalSeekingPolicy(walk.WAYPOINTS, pace=pace)) as w:
        servo = WheelSpeedServo(w.robot)
        while w.t < duration:
            servo.command(*walk.drive_command(w.t), w.dt)
            w.step()
            base, rb = w.base_frame()
            pos, rh = w.robot.link_frame(w.robot.lead.imu)
            rec.t.append(w.t)
            rec.position.append((pos - base) @ rb)
            rec.rotation.append(rb.T @ rh)
            rec.yaw_rate.append(float(rb[:, 2] @ w.pose().angular_velocity))
            t_next = min(w.t + w.dt, duration) - 1e-12  # the state of this step holds until the next
            for t in _tick(enc_clock, 1.0 / desc.encoder_rate_hz, t_next):
                raw = w.joints().raw
                rec.samples.append((t, ENCODERS, tuple(j.theta_from_raw(raw_angle(m.position(float(a))))
                                                       for j, m, a in zip(joints, mae2, raw, strict=True))))
            for t in _tick(imu_clock, 1.0 / desc.imu_rate_hz, t_next):
                r = mti.sample(t, imu_truth(w.imu()))
                rec.samples.append((t, IMU, (*r.acc.tolist(), *r.gyr.tolist())))
            for t in _tick(odo_clock, 1.0 / desc.control.rate_hz, t_next):
                wh = w.wheels()
                left, right = (geometry.wheel_rad_s(geometry.counts_per_s(s.speed))
                               for s in (wh.left, wh.right))
                rec.samples.append((t, ODOMETRY, (geometry.yaw_rate(left, right),)))
    rec.samples.sort(key=lambda s: (s[0], s[1]))
    return rec


@dataclass
class Trace:
    """One variant's estimates at the control ticks and their errors against the truth at the same time."""

    t: FloatArray
    position_error: FloatArray  # N x 3, m, base frame
    attitude_error: FloatArray  # N, rad


def _errors(rec: Recording, times: list[float], pos: list[tuple[float, ...]],
            quat: list[tuple[float, ...]]) -> Trace:
    perr, aerr = [], []
    for t, p, q in zip(times, pos, quat, strict=True):
        i = rec.at(t)
        perr.append(np.asarray(p) - rec.position[i])
        qt = matrix_to_quat(tuple(rec.rotation[i].ravel().tolist()))
        aerr.append(float(np.linalg.norm(quat_log(quat_mul((q[0], -q[1], -q[2], -q[3]), qt)))))
    return Trace(np.array(times), np.array(perr), np.array(aerr))


def replay(desc: RobotDescription, rec: Recording) -> dict[str, Trace]:
    """The recording through the core's fusion, every variant on the same samples, read at TICK_HZ."""
    chain = Chain.from_linkage(desc.linkage)
    fusions = {"EKF paper": HandFusion(desc, "paper", base_rate="none"),
               "EKF discrete": HandFusion(desc, base_rate="none"),
               "EKF discrete + odometry": HandFusion(desc, base_rate="odometry"),
               "EKF discrete + gyro-linkage": HandFusion(desc, base_rate="linkage")}
    est: dict[str, tuple[list[float], list[tuple[float, ...]], list[tuple[float, ...]]]] = {
        v: ([], [], []) for v in VARIANTS}
    latest: tuple[float, tuple[float, ...]] | None = None
    tick = [1.0 / TICK_HZ]
    for t, kind, data in rec.samples:
        for _ in _tick(tick, 1.0 / TICK_HZ, t):
            for name, fusion in fusions.items():
                e = fusion.estimate()
                if e is not None:
                    ts, ps, qs = est[name]
                    ts.append(e.t)
                    ps.append(e.position)
                    qs.append(e.quaternion)
            if latest is not None:
                pose = fk(chain, latest[1])
                ts, ps, qs = est["linkage FK"]
                ts.append(latest[0])
                ps.append(pose.p)
                qs.append(matrix_to_quat(pose.R))
        for fusion in fusions.values():
            if kind == ENCODERS:
                fusion.add_joints(t, data)
            elif kind == IMU:
                fusion.add_imu(t, data[:3], data[3:])
            else:
                fusion.add_base_rate(t, data[0])  # used by base_rate="odometry" only
        if kind == ENCODERS:
            latest = (t, data)
    return {name: _errors(rec, *est[name]) for name in VARIANTS}


@dataclass(frozen=True)
class Figures:
    """Per variant: on the straight (jitter = RMS of the high-passed error), in the turn (RMS and max)."""

    jitter_mm: float
    straight_rms_mm: float
    straight_attitude_deg: float
    turn_rms_mm: float
    turn_max_mm: float
    turn_attitude_rms_deg: float
    turn_attitude_max_deg: float


def _window(t: FloatArray, spans: tuple[tuple[float, float], ...]) -> NDArray[np.bool_]:
    inside = np.zeros(len(t), dtype=bool)
    for a, b in spans:
        inside |= (t >= a) & (t < b)
    return inside


def figures(trace: Trace) -> Figures:
    e = trace.position_error
    n = max(1, round(HIGH_PASS * TICK_HZ)) | 1
    smooth = np.stack([np.convolve(np.pad(e[:, k], n // 2, mode="edge"), np.ones(n) / n, "valid")
                       for k in range(3)], axis=1)
    hp = e - smooth
    s, u = _window(trace.t, STRAIGHT), _window(trace.t, (TURN,))

    def rms(v: FloatArray) -> float:
        return float(np.sqrt(np.mean(np.sum(v * v, axis=1) if v.ndim == 2 else v * v)))

    deg = math.degrees
    norm = np.linalg.norm(e[u], axis=1)
    return Figures(1000 * rms(hp[s]), 1000 * rms(e[s]), deg(rms(trace.attitude_error[s])), 1000 * rms(e[u]),
                   1000 * float(norm.max()), deg(rms(trace.attitude_error[u])),
                   deg(float(trace.attitude_error[u].max())))


def odometry_error(rec: Recording) -> tuple[float, float]:
    """(RMS of odometry's yaw rate minus the base's true one, deg/s; the base's turn over the arc, deg)."""
    diff = [d[0] - rec.yaw_rate[rec.at(t)] for t, k, d in rec.samples if k == ODOMETRY]
    t, rate = np.array(rec.t), np.array(rec.yaw_rate)
    arc = (t >= TURN[0]) & (t < TURN[1])
    turn = float(rate[arc].sum()) * (t[1] - t[0])
    return math.degrees(float(np.sqrt(np.mean(np.square(diff))))), math.degrees(turn)
