"""The test robot: a two-wheeled differential drive with two casters, the lead's mast and the linkage.

Robot frame: origin on the floor under the midpoint of the wheel axle, x forward, y left, z up; the
description's mounts (laser, StarGazer, lead base) are given in it. pybullet's base link (the chassis)
sits at axle height, so every mount is lowered by the wheel radius in the URDF.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p
from numpy.typing import NDArray

from pybullet_world import linkage, rotations, urdf
from pybullet_world.rotations import clamp
from pybullet_world.spec import Description

WHEEL_MASS = 3.0  # kg, 13-inch wheel with hub
WHEEL_WIDTH = 0.05
CASTER_RADIUS = 0.06  # m: climbs the rough floor's 2 cm strips
DECK_BOTTOM, DECK_TOP = 0.08, 0.26  # m above the floor: the laser at 0.30 looks over the deck
MAST_SIZE = 0.08
MAST_GAP = 0.05  # m between the mast's top and the lead base (the Kinect's pinhole)
WHEEL_FRICTION = 1.0


@dataclass(frozen=True)
class WheelState:
    """One wheel, at the wheel axle (the drive multiplies by its gear ratio)."""

    angle: float  # rad, unwrapped, positive rolls the robot forward
    speed: float  # rad/s
    torque: float  # N m applied by the drive in the last step
    load: float  # N m opposing the drive: applied torque minus the wheel's own inertial torque


def _build(desc: Description) -> urdf.Builder:
    base = desc.base
    r = base.wheel_radius
    deck_h = DECK_TOP - DECK_BOTTOM
    mount = desc.linkage.mount
    mast_h = float(mount[2]) - MAST_GAP - DECK_TOP
    chassis = [
        urdf.Shape("cylinder", (base.diameter / 2, deck_h), (0.0, 0.0, DECK_BOTTOM + deck_h / 2 - r)),
        urdf.Shape("box", (MAST_SIZE, MAST_SIZE, mast_h),
                   (float(mount[0]), float(mount[1]), DECK_TOP + mast_h / 2 - r)),
    ]
    # The chassis carries the whole mass minus the wheels. Its centre of mass is put at the link origin
    # (the deck's centre is within 1 cm of axle height) because pybullet reports a base's pose at its COM.
    chassis_mass = base.mass - 2 * WHEEL_MASS
    b = urdf.Builder()
    b.link("chassis", chassis_mass, chassis, (0.0, 0.0, 0.0), urdf.inertia_of(chassis[0], chassis_mass),
           rgba="0.2 0.3 0.6 1")
    # A wheel collides as a ball of its radius: Bullet's cylinder-plane contact jumps round the rim as it
    # rolls and rocks the base, a ball rolls smoothly (it meets a bump a little early from the side).
    wheel = urdf.Shape("cylinder", (r, WHEEL_WIDTH), rpy=(math.pi / 2, 0.0, 0.0))
    for side, y in (("left", base.track_width / 2), ("right", -base.track_width / 2)):
        b.link(f"wheel_{side}", WHEEL_MASS, [wheel], rgba="0.1 0.1 0.1 1", inertia=_wheel_inertia(r),
               collision=[urdf.Shape("sphere", (r,))])
        b.joint(f"wheel_{side}", "continuous", "chassis", f"wheel_{side}", (0.0, y, 0.0),
                axis=(0.0, 1.0, 0.0))
    caster_x = base.diameter / 2 - CASTER_RADIUS - 0.04
    for name, x in (("front", caster_x), ("rear", -caster_x)):
        b.link(f"caster_{name}", 0.2, [urdf.Shape("sphere", (CASTER_RADIUS,))])
        b.joint(f"caster_{name}", "fixed", "chassis", f"caster_{name}", (x, 0.0, CASTER_RADIUS - r))
    linkage.add_to(b, desc.linkage, "chassis", (float(mount[0]), float(mount[1]), float(mount[2]) - r))
    return b


def _wheel_inertia(r: float) -> urdf.Vec3:
    # Inertia in the link frame (axle along y): the disc's polar moment about y.
    ixx = WHEEL_MASS * (3 * r * r + WHEEL_WIDTH**2) / 12
    return (ixx, 0.5 * WHEEL_MASS * r * r, ixx)


class Robot:
    """The robot multibody: torque-driven wheels, frictionless casters, the passive lead linkage."""

    def __init__(self, client: int, desc: Description, x: float, y: float, yaw: float) -> None:
        self.client = client
        self.desc = desc
        self.wheel_radius = desc.base.wheel_radius
        build = _build(desc)
        self.visuals = build.visuals  # link name -> shapes, for the ray caster
        # Implicit cylinders: by default pybullet turns URDF cylinders into hulls with a 4 cm margin.
        self.body = build.load(client, "robot", (x, y, self.wheel_radius + 0.002),
                               p.URDF_USE_INERTIA_FROM_FILE | p.URDF_USE_IMPLICIT_CYLINDER)
        p.resetBasePositionAndOrientation(self.body, (x, y, self.wheel_radius + 0.002),
                                          p.getQuaternionFromEuler((0.0, 0.0, yaw)), physicsClientId=client)
        self.lead = linkage.index(client, self.body, [j.name for j in desc.linkage.joints])
        names = {p.getJointInfo(self.body, i, physicsClientId=client)[1].decode(): i
                 for i in range(p.getNumJoints(self.body, physicsClientId=client))}
        self.wheels = (names["wheel_left"], names["wheel_right"])
        self.casters = (names["caster_front"], names["caster_rear"])
        self._wheel_inertia = _wheel_inertia(self.wheel_radius)[1]
        for w in self.wheels:
            # Free the wheels from pybullet's default velocity motor: the drives set torque.
            p.setJointMotorControl2(self.body, w, p.VELOCITY_CONTROL, force=0.0, physicsClientId=client)
            p.changeDynamics(self.body, w, lateralFriction=WHEEL_FRICTION, physicsClientId=client)
        for c in self.casters:
            p.changeDynamics(self.body, c, lateralFriction=0.0, spinningFriction=0.0, rollingFriction=0.0,
                             physicsClientId=client)
        linkage.set_friction(client, self.lead)
        self._torque = (0.0, 0.0)
        self._brake = (0.0, 0.0)
        self._speed = (0.0, 0.0)
        self._load = (0.0, 0.0)

    # -- the drives' interface ------------------------------------------------------------------------
    def set_wheel_torques(self, left: float, right: float) -> None:
        """Torque at each wheel axle (N m), held until changed; positive drives the robot forward."""
        self._torque = (float(left), float(right))

    def set_wheel_brakes(self, left: float, right: float) -> None:
        """The holding torque (N m at the axle) each wheel's brake can hold, 0 when released; held until
        changed. A braked wheel is held still up to that torque (static friction), its drive's torque not
        applied (the drives engage their brakes only with the power stage off)."""
        self._brake = (float(left), float(right))

    def apply(self) -> None:
        """Before each physics step: pybullet clears external torques every step."""
        c = self.client
        for w, tau, brake in zip(self.wheels, self._torque, self._brake, strict=True):
            if brake > 0.0:
                p.setJointMotorControl2(self.body, w, p.VELOCITY_CONTROL, targetVelocity=0.0, force=brake,
                                        physicsClientId=c)
            else:
                p.setJointMotorControl2(self.body, w, p.TORQUE_CONTROL, force=tau, physicsClientId=c)

    def after_step(self, dt: float) -> None:
        speeds = tuple(s[1] for s in p.getJointStates(self.body, self.wheels, physicsClientId=self.client))
        self._load = tuple(tau - self._wheel_inertia * (w1 - w0) / dt
                           for tau, w0, w1 in zip(self._torque, self._speed, speeds, strict=True))
        self._speed = speeds

    def wheel_states(self) -> tuple[WheelState, WheelState]:
        st = p.getJointStates(self.body, self.wheels, physicsClientId=self.client)
        left, right = (WheelState(s[0], s[1], tau, load)
                       for s, tau, load in zip(st, self._torque, self._load, strict=True))
        return left, right

    # -- poses ------------------------------------------------------------------------------------------
    def pose(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Robot frame in the world: position of the floor point under the axle and the 3x3 rotation."""
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        rot = rotations.matrix(orn)
        return np.asarray(pos, dtype=float) - rot[:, 2] * self.wheel_radius, rot

    def heading_and_speed(self) -> tuple[float, float]:
        """Yaw (rad) and horizontal speed (m/s) of the chassis: the cheap query the user needs every step."""
        _, (x, y, z, w) = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        (vx, vy, _), _ = p.getBaseVelocity(self.body, physicsClientId=self.client)
        return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)), math.hypot(vx, vy)

    def twist(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        lin, ang = p.getBaseVelocity(self.body, physicsClientId=self.client)
        return np.asarray(lin, dtype=float), np.asarray(ang, dtype=float)

    def link_frame(self, link: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World position and 3x3 rotation of a link's URDF frame."""
        s = p.getLinkState(self.body, link, computeForwardKinematics=True, physicsClientId=self.client)
        return np.asarray(s[4], dtype=float), rotations.matrix(s[5])


class WheelSpeedServo:
    """A PI wheel-speed loop for world-only runs (tests, benchmarks), in place of a drive's motor model."""

    def __init__(self, robot: Robot, kp: float = 40.0, ki: float = 200.0, limit: float = 45.0) -> None:
        self.robot, self.kp, self.ki, self.limit = robot, kp, ki, limit
        self._integral = [0.0, 0.0]

    def command(self, v: float, omega: float, dt: float) -> None:
        """Body speed v (m/s) and turn rate omega (rad/s) -> wheel torques for the next step."""
        half = self.robot.desc.base.track_width / 2
        targets = ((v - omega * half) / self.robot.wheel_radius, (v + omega * half) / self.robot.wheel_radius)
        torques = []
        for i, (target, state) in enumerate(zip(targets, self.robot.wheel_states(), strict=True)):
            err = target - state.speed
            wind = self.limit / self.ki  # anti-windup: the integral alone may reach the torque limit
            self._integral[i] = clamp(self._integral[i] + err * dt, -wind, wind)
            tau = self.kp * err + self.ki * self._integral[i]
            torques.append(clamp(tau, -self.limit, self.limit))
        self.robot.set_wheel_torques(torques[0], torques[1])
