"""The lead's serial linkage as URDF parts, generated from the description's standard DH rows.

Standard DH, T_i^{i-1} = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i): URDF applies a joint's rotation last,
so the link after joint i is frame i-1 turned by theta_i, and the constant Tz(d_i) Tx(a_i) Rx(alpha_i)
becomes the origin of joint i+1 (and of the fixed IMU joint, composed with T_s^8).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p
from numpy.typing import NDArray

from pybullet_world import urdf
from pybullet_world.rotations import rx, rz
from pybullet_world.spec import FixedRow, Linkage

BASE_LINK = "lead_base"
IMU_LINK = "lead_imu"
TUBE_RADIUS = 0.012  # aluminium tube of the fabricated linkage (Figure 3)
TUBE_MASS_PER_M = 0.35  # kg/m
ENCODER_MASS = 0.03  # kg, MAE2 encoder and its bracket
IMU_MASS = 0.05  # kg, MTi
IMU_SIZE = (0.058, 0.058, 0.033)  # m, MTi housing
FRICTION = 0.02  # N m, Coulomb friction of each passive joint (encoder bearing)
DAMPING = 0.005  # N m s/rad
JOINT_GAP = 0.03  # m of bare shaft and encoder before a tube starts


def constant_part(alpha: float, a: float, d: float) -> NDArray[np.float64]:
    """Tz(d) Tx(a) Rx(alpha) as a 4x4 matrix."""
    t = np.eye(4)
    t[:3, :3] = rx(alpha)
    t[:3, 3] = (a, 0.0, d)
    return t


def imu_offset(last_alpha: float, last_a: float, last_d: float, imu: FixedRow) -> NDArray[np.float64]:
    """The IMU frame in the link after joint 8: joint 8's constant part times T_s^8."""
    ts = np.eye(4)
    ts[:3, :3] = rz(imu.theta) @ rx(imu.alpha)
    ts[:3, 3] = rz(imu.theta) @ np.array([imu.a, 0.0, imu.d])
    return constant_part(last_alpha, last_a, last_d) @ ts


def _origin(t: NDArray[np.float64]) -> tuple[urdf.Vec3, urdf.Vec3]:
    return (float(t[0, 3]), float(t[1, 3]), float(t[2, 3])), urdf.rpy_from_matrix(t[:3, :3])


def _segment(a: float, d: float) -> tuple[float, list[urdf.Shape], urdf.Vec3]:
    """Mass, shape and centre of mass of the tube from the joint to the next frame's origin (a, 0, d).

    The encoders are mass only, and each tube starts JOINT_GAP from its joint, so the Kinect's pinhole
    at joint 1 lies outside every shape."""
    length = math.hypot(a, d)
    if length < 1e-9:
        return ENCODER_MASS, [], (0.0, 0.0, 0.0)
    gap = min(JOINT_GAP, length / 2)
    pitch = math.atan2(a, d)  # turns the tube's z axis onto (a, 0, d)
    mid = (gap + length) / 2 / length
    tube = urdf.Shape("cylinder", (TUBE_RADIUS, length - gap), (a * mid, 0.0, d * mid), (0.0, pitch, 0.0))
    mass = TUBE_MASS_PER_M * length
    share = mass / (mass + ENCODER_MASS)
    return mass + ENCODER_MASS, [tube], (a / 2 * share, 0.0, d / 2 * share)


def reach(linkage: Linkage) -> float:
    """The handle's farthest distance from the base (m): every row's a and d laid end to end."""
    rows = [*linkage.joints, linkage.imu]
    return float(sum(abs(r.a) + abs(r.d) for r in rows))


def add_to(b: urdf.Builder, linkage: Linkage, parent: str, mount_xyz: urdf.Vec3) -> None:
    """Links and joints of the linkage, its base fixed to `parent` at `mount_xyz` (axes aligned)."""
    # The base link has no shape: its origin is the Kinect's pinhole, from where the depth rays start.
    b.link(BASE_LINK, ENCODER_MASS, [])
    b.joint("lead_mount", "fixed", parent, BASE_LINK, mount_xyz)
    prev = BASE_LINK
    origin = np.eye(4)
    for j in linkage.joints:
        mass, shapes, com = _segment(j.a, j.d)
        child = f"lead_{j.name}"
        b.link(child, mass, shapes, com, rgba="0.8 0.8 0.85 1")
        xyz, rpy = _origin(origin)
        b.joint(j.name, "revolute", prev, child, xyz, rpy, limits=(j.lower, j.upper))
        prev, origin = child, constant_part(j.alpha, j.a, j.d)
    last = linkage.joints[-1]
    xyz, rpy = _origin(imu_offset(last.alpha, last.a, last.d, linkage.imu))
    # The IMU's centre of mass sits at its frame so pybullet's link velocity is the sensor's velocity.
    b.link(IMU_LINK, IMU_MASS, [urdf.Shape("box", IMU_SIZE)], rgba="1 0.5 0 1")
    b.joint("lead_imu_fixed", "fixed", prev, IMU_LINK, xyz, rpy)


@dataclass(frozen=True)
class LinkageIndex:
    """pybullet indices of the linkage inside the robot multibody."""

    body: int
    base: int
    joints: tuple[int, ...]
    imu: int


def index(client: int, body: int, names: list[str]) -> LinkageIndex:
    by_name = {}
    for i in range(p.getNumJoints(body, physicsClientId=client)):
        info = p.getJointInfo(body, i, physicsClientId=client)
        by_name[info[1].decode()] = i
        by_name["link:" + info[12].decode()] = i
    return LinkageIndex(body, by_name["link:" + BASE_LINK], tuple(by_name[n] for n in names),
                        by_name["link:" + IMU_LINK])


def set_friction(client: int, ix: LinkageIndex, friction: float = FRICTION, damping: float = DAMPING) -> None:
    """Passive joints: a zero-velocity motor capped at the friction torque is Coulomb friction."""
    for j in ix.joints:
        p.setJointMotorControl2(ix.body, j, p.VELOCITY_CONTROL, targetVelocity=0.0, force=friction,
                                physicsClientId=client)
        p.changeDynamics(ix.body, j, jointDamping=damping, physicsClientId=client)


def angles(client: int, ix: LinkageIndex) -> tuple[float, ...]:
    return tuple(s[0] for s in p.getJointStates(ix.body, ix.joints, physicsClientId=client))


def reset(client: int, ix: LinkageIndex, theta: list[float] | tuple[float, ...]) -> None:
    for j, q in zip(ix.joints, theta, strict=True):
        p.resetJointState(ix.body, j, q, 0.0, physicsClientId=client)
