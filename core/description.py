"""The robot description (core/data/robot.toml): one validated, typed object for the core and the world.

Angles are converted to radians here; every error names the file and the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from core.config import Section

DEFAULT_PATH = Path(str(resources.files("core") / "data" / "robot.toml"))


@dataclass(frozen=True)
class DhJoint:
    """One revolute joint in standard DH form. theta is the joint variable; the rest are constant."""

    name: str
    alpha: float  # rad
    a: float  # m
    d: float  # m
    zero_offset: float  # rad: raw encoder angle at theta = 0
    direction: int  # +1 or -1: sign of theta against the encoder's counting direction
    lower: float  # rad
    upper: float  # rad

    def theta_from_raw(self, raw: float) -> float:
        """Joint angle (rad, wrapped to (-pi, pi]) from the encoder's absolute angle (rad)."""
        return wrap_pi(self.direction * (raw - self.zero_offset))

    def raw_from_theta(self, theta: float) -> float:
        """Encoder's absolute angle in [0, 2 pi) for joint angle theta: the inverse of theta_from_raw."""
        return (self.zero_offset + self.direction * theta) % (2.0 * math.pi)


@dataclass(frozen=True)
class FixedDh:
    theta: float
    alpha: float
    a: float
    d: float


@dataclass(frozen=True)
class Linkage:
    joints: tuple[DhJoint, ...]
    imu: FixedDh  # T_s^8 of eq. 1
    mount: NDArray[np.float64]  # base frame origin in the robot frame (m)


@dataclass(frozen=True)
class Kinect:
    rotation: NDArray[np.float64]  # 3x3, optical frame -> base frame
    translation: NDArray[np.float64]  # optical centre in the base frame
    rate_hz: float


@dataclass(frozen=True)
class User:
    upper_arm: float  # L_UA
    lower_arm: float  # L_LA
    handedness: str  # "right" (the paper) or "left"


@dataclass(frozen=True)
class Outputs:
    theta_v_limit: float  # rad
    trim_speed: float  # m (eq. 18 default resolved)
    trim_turn: float  # rad


@dataclass(frozen=True)
class EkfNoise:
    p0: tuple[float, float, float]  # diagonals for the position, velocity, attitude blocks
    q: tuple[float, float, float]
    r: tuple[float, float, float]


@dataclass(frozen=True)
class Control:
    desired_distance: float
    rate_hz: float
    max_speed: float
    max_accel: float
    max_turn_rate: float
    max_turn_accel: float


@dataclass(frozen=True)
class Base:
    diameter: float
    wheel_radius: float
    track_width: float
    gear_ratio: float
    mass: float


@dataclass(frozen=True)
class Motor:
    rated_power: float
    rated_torque: float
    peak_torque: float
    rated_speed_rpm: float
    max_speed_rpm: float
    encoder_counts: int


@dataclass(frozen=True)
class Mounted:
    xyz: NDArray[np.float64]


@dataclass(frozen=True)
class RobotDescription:
    file: str
    linkage: Linkage
    kinect: Kinect
    imu_rate_hz: float
    encoder_rate_hz: float
    encoder_resolution: int
    user: User
    outputs: Outputs
    ekf: EkfNoise
    control: Control
    base: Base
    motor: Motor
    laser: Mounted
    laser_fov: tuple[float, float]  # rad
    stargazer: Mounted
    # [vfh], [localisation], [waypoints]: read (and checked) by core.navigation_config, whose loaders
    # need the geometry above; the navigation's modules import this one, so it cannot call them
    navigation: dict[str, Section]


REACH = 5.0  # m: a part's place on the robot, or a link's length, is within a few metres
ANGLE = 360.0  # deg: an angle in the description is within a turn either way
VARIANCE = 1e6  # the EKF's noise variances: beyond, its covariance arithmetic loses all precision
RATE = 10_000.0  # Hz: a sensor's or the control loop's rate
NAVIGATION_TABLES = ("vfh", "localisation", "waypoints")


def wrap_pi(angle: float) -> float:
    """Wrap to (-pi, pi]."""
    w = math.remainder(angle, 2.0 * math.pi)
    return math.pi if w == -math.pi else w


def _rotation(sec: Section, name: str) -> NDArray[np.float64]:
    rows = sec.raw(name)
    if not isinstance(rows, list) or len(rows) != 3:
        raise sec.error(name, "expected three rows of three numbers")
    try:
        m = np.array(rows, dtype=float)
    except (TypeError, ValueError):
        raise sec.error(name, "expected three rows of three numbers") from None
    if m.shape != (3, 3):
        raise sec.error(name, "expected three rows of three numbers")
    if not np.all(np.abs(m) <= 1.0 + 1e-6):  # NaN fails too
        raise sec.error(name, "is not a rotation matrix (its entries are within -1..1)")
    if not np.allclose(m @ m.T, np.eye(3), atol=1e-6) or abs(np.linalg.det(m) - 1.0) > 1e-6:
        raise sec.error(name, "is not a rotation matrix (orthonormal, determinant 1)")
    return m


def _variances(sec: Section, name: str) -> tuple[float, float, float]:
    v = sec.numbers(name, length=3, min=0.0, max=VARIANCE)
    return (v[0], v[1], v[2])


def _place(sec: Section, name: str) -> NDArray[np.float64]:
    return np.array(sec.numbers(name, length=3, min=-REACH, max=REACH))


def _joint(sec: Section) -> DhJoint:
    direction = sec.integer("direction", min=-1, max=1)
    if direction == 0:
        raise sec.error("direction", "must be 1 or -1")
    lower = math.radians(sec.number("min_deg", min=-ANGLE, max=ANGLE))
    upper = math.radians(sec.number("max_deg", min=-ANGLE, max=ANGLE))
    if lower >= upper:
        raise sec.error("max_deg", "must be above min_deg")
    joint = DhJoint(
        name=sec.text("name"),
        alpha=math.radians(sec.number("alpha_deg", min=-ANGLE, max=ANGLE)),
        a=sec.number("a", min=-REACH, max=REACH),
        d=sec.number("d", min=-REACH, max=REACH),
        zero_offset=math.radians(sec.number("zero_offset_deg", min=0.0, max=ANGLE)),
        direction=direction,
        lower=lower,
        upper=upper,
    )
    sec.finish()
    return joint


def load(path: str | Path = DEFAULT_PATH) -> RobotDescription:
    """Load and validate a robot description; raises core.config.ConfigError naming file and key."""
    top = Section.load(path)

    lk = top.table("linkage")
    lk.text("convention", choices=("standard",))
    joints = tuple(_joint(j) for j in lk.tables("joints"))
    if len(joints) != 8:
        raise lk.error("joints", f"the intelligent lead has 8 joints, got {len(joints)}")
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        raise lk.error("joints", "joint names must be unique")
    imu_sec = lk.table("imu")
    imu = FixedDh(
        theta=math.radians(imu_sec.number("theta_deg", min=-ANGLE, max=ANGLE)),
        alpha=math.radians(imu_sec.number("alpha_deg", min=-ANGLE, max=ANGLE)),
        a=imu_sec.number("a", min=-REACH, max=REACH),
        d=imu_sec.number("d", min=-REACH, max=REACH),
    )
    imu_sec.finish()
    mount_sec = lk.table("mount")
    linkage = Linkage(joints, imu, _place(mount_sec, "xyz"))
    mount_sec.finish()
    lk.finish()

    ks = top.table("kinect")
    kinect = Kinect(_rotation(ks, "rotation"), _place(ks, "translation"),
                    ks.number("rate_hz", min=1.0, max=RATE))
    ks.finish()

    imu_rate = top.table("imu")
    imu_hz = imu_rate.number("rate_hz", min=1.0, max=RATE)
    imu_rate.finish()
    enc = top.table("encoders")
    enc_hz = enc.number("rate_hz", min=1.0, max=RATE)
    enc_res = enc.integer("resolution", min=2, max=1 << 24)  # counts per turn: 24-bit encoders
    enc.finish()

    us = top.table("user")
    user = User(us.number("upper_arm", min=0.05, max=1.0), us.number("lower_arm", min=0.05, max=1.0),
                us.text("handedness", choices=("right", "left")))
    us.finish()

    out = top.table("outputs")
    trim = out.raw("trim_speed")
    if trim == "default":
        trim_speed = math.hypot(user.upper_arm, user.lower_arm)  # eq. 18
    else:
        trim_speed = out.number("trim_speed", min=0.0, max=2.0)  # m: an arm's reach
    outputs = Outputs(math.radians(out.number("theta_v_limit_deg", min=0.0, max=180.0)), trim_speed,
                      math.radians(out.number("trim_turn_deg", min=0.0, max=180.0)))
    out.finish()

    es = top.table("ekf")
    ekf = EkfNoise(_variances(es, "p0"), _variances(es, "q"), _variances(es, "r"))
    es.finish()

    cs = top.table("control")
    control = Control(cs.number("desired_distance", min=0.0, max=3.0),  # m: within the lead's reach
                      cs.number("rate_hz", min=1.0, max=1000.0),
                      cs.number("max_speed", min=0.0, max=3.0),  # m/s: a guide robot at a run
                      cs.number("max_accel", min=0.0, max=10.0),  # m/s^2: about 1 g
                      cs.number("max_turn_rate", min=0.0, max=2 * math.pi),  # rad/s: a turn a second
                      cs.number("max_turn_accel", min=0.0, max=20.0))  # rad/s^2
    cs.finish()

    bs = top.table("base")
    base = Base(bs.number("diameter", min=0.1, max=REACH), bs.number("wheel_radius", min=0.01, max=1.0),
                bs.number("track_width", min=0.05, max=REACH), bs.number("gear_ratio", min=1.0, max=1000.0),
                bs.number("mass", min=1.0, max=10_000.0))  # kg
    bs.finish()

    ms = top.table("motor")
    motor = Motor(ms.number("rated_power", min=1.0, max=100_000.0),  # W
                  ms.number("rated_torque", min=0.0, max=1000.0),  # N m
                  ms.number("peak_torque", min=0.0, max=1000.0),
                  ms.number("rated_speed_rpm", min=1.0, max=100_000.0),
                  ms.number("max_speed_rpm", min=1.0, max=100_000.0),
                  ms.integer("encoder_counts", min=1, max=1 << 30))  # the drive's int32 position
    if motor.peak_torque < motor.rated_torque:
        raise ms.error("peak_torque", "must be at least rated_torque")
    ms.finish()

    ls = top.table("laser")
    laser = Mounted(_place(ls, "xyz"))
    fov = ls.numbers("fov_deg", length=2, min=-ANGLE, max=ANGLE)
    if not -135.0 <= fov[0] < fov[1] <= 135.0:
        raise ls.error("fov_deg", "must be increasing within the UTM-30LX's -135..135 deg")
    ls.finish()

    ss = top.table("stargazer")
    stargazer = Mounted(_place(ss, "xyz"))
    ss.finish()
    navigation = {name: top.table(name) for name in NAVIGATION_TABLES}
    top.finish()

    return RobotDescription(str(path), linkage, kinect, imu_hz, enc_hz, enc_res, user, outputs, ekf,
                            control, base, motor, laser, (math.radians(fov[0]), math.radians(fov[1])),
                            stargazer, navigation)
