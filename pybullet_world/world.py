"""The world: lab, robot with its lead, and the user, stepped at a fixed rate; truth for every emulator.

One `step()` is one physics step (240 Hz by default): the user moves to the new time and the grip
follows the hand, the wheel torques are applied, pybullet integrates. Truth getters read the state after
the last step; nothing here reads a clock, so a seeded run is reproducible bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pybullet as p

from pybullet_world import lab as lab_mod
from pybullet_world import linkage, sensors
from pybullet_world.grip import Grip
from pybullet_world.policy import ScriptedPolicy, UserPolicy
from pybullet_world.raycast import Intrinsics, Scene, planar_directions
from pybullet_world.robot import Robot
from pybullet_world.scene import WorldScene
from pybullet_world.spec import Description
from pybullet_world.traits import Traits
from pybullet_world.truth import (
    DepthTruth,
    ImuTruth,
    JointsTruth,
    LaserTruth,
    PoseTruth,
    SkeletonTruth,
    UserTruth,
    Vec,
    WheelsTruth,
)
from pybullet_world.user import Person

GRAVITY = 9.81
PHYSICS_HZ = 240.0
SOLVER_ITERATIONS = 20  # enough for the grip and the contacts (pybullet's 50 costs twice as much)
# Error reduction of joints and constraints per step: at pybullet's 0.2 the handle trails a walking hand by
# 2 cm (changeConstraint's own erp is not used by the solver), at 0.8 by 1 mm.
GRIP_ERP = 0.8
START = (1.0, 1.5, math.pi / 2)  # the track's first corner (sec. 4.2), facing +y
# share of the linkage's stretched length the handle is taken to reach: its joint limits and the
# singular straight pose keep it from the whole sphere (at 0.95 the stretched linkage dragged the robot)
HANDLE_REACH = 0.85


class World:
    def __init__(self, desc: Description, *, floor: str = "flat", seed: int = 0,
                 policy: UserPolicy | None = None, start: tuple[float, float, float] = START,
                 dt: float = 1.0 / PHYSICS_HZ, traits: Traits | None = None) -> None:
        """`traits`: who the user is (default: the description's user, pybullet_world.traits)."""
        self.desc, self.dt, self.t, self.seed, self.start = desc, dt, 0.0, seed, start
        self.client = p.connect(p.DIRECT)
        c = self.client
        p.setGravity(0.0, 0.0, -GRAVITY, physicsClientId=c)
        p.setPhysicsEngineParameter(fixedTimeStep=dt, numSolverIterations=SOLVER_ITERATIONS, erp=GRIP_ERP,
                                    deterministicOverlappingPairs=1, physicsClientId=c)
        self.traits = traits or Traits.standard(desc.user)
        gap = self.traits.prefer  # the user starts where they like to walk
        x, y, yaw = start
        behind = (x - (gap + 0.3) * math.cos(yaw), y - (gap + 0.3) * math.sin(yaw))
        self.lab = lab_mod.build(c, floor, seed, clear=[(x, y, 0.5), (*behind, 0.4)])
        self.robot = Robot(c, desc, x, y, yaw)
        base, _ = self.base_frame()
        heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        ux, uy = base[:2] - gap * heading[:2]
        self.user = Person(c, self.traits, policy or ScriptedPolicy([]), ux, uy, yaw,
                           reach=HANDLE_REACH * linkage.reach(desc.linkage))
        self.user.ignore_contacts(self.robot.body)
        self._reach_for_the_hand()
        self.grip = Grip(c, self.robot.body, self.robot.lead.imu)
        self.grip.grasp(self.user.hand, self.user.pelvis_rot)
        self._imu_velocity = self._imu_twist()[0]
        self._imu_accel = np.zeros(3)
        self._scene: WorldScene | None = None
        self._scene_t = -1.0

    def close(self) -> None:
        if self.client >= 0:
            p.disconnect(self.client)
            self.client = -1

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _reach_for_the_hand(self) -> None:
        """Start with the handle in the user's hand: iterate pybullet's IK for the IMU link."""
        lead, body = self.robot.lead, self.robot.body
        movable = [i for i in range(p.getNumJoints(body, physicsClientId=self.client))
                   if p.getJointInfo(body, i, physicsClientId=self.client)[2] != p.JOINT_FIXED]
        joints = self.desc.linkage.joints
        lower = [joints[lead.joints.index(i)].lower if i in lead.joints else -10.0 for i in movable]
        upper = [joints[lead.joints.index(i)].upper if i in lead.joints else 10.0 for i in movable]
        for _ in range(20):
            q = p.calculateInverseKinematics(
                body, lead.imu, self.user.hand.tolist(), lowerLimits=lower, upperLimits=upper,
                jointRanges=[u - lo for u, lo in zip(upper, lower, strict=True)],
                restPoses=[0.0] * len(movable), maxNumIterations=200, physicsClientId=self.client)
            linkage.reset(self.client, lead, [q[movable.index(j)] for j in lead.joints])

    # -- stepping ---------------------------------------------------------------------------------------
    def hold(self) -> None:
        """One step of time in which nothing moves: the world before a run begins (the robot's computer
        is still starting; the user waits, the robot stands)."""
        self.t += self.dt

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            t1 = self.t + self.dt
            base, _ = self.base_frame()
            yaw, speed = self.robot.heading_and_speed()
            self.user.update(t1, self.dt, base, yaw, speed)
            if self.user.command.grip:
                self.grip.grasp(self.user.hand, self.user.pelvis_rot)
                self.grip.move(self.user.hand, self.user.pelvis_rot)
            else:
                self.grip.release()
            self.robot.apply()
            p.stepSimulation(physicsClientId=self.client)
            self.robot.after_step(self.dt)
            v = self._imu_twist()[0]
            self._imu_accel = (v - self._imu_velocity) / self.dt
            self._imu_velocity = v
            self.t = t1

    # -- frames -----------------------------------------------------------------------------------------
    def base_frame(self) -> tuple[Vec, Vec]:
        """The lead base (navigation frame) in the world: position, 3x3 rotation."""
        return self.robot.link_frame(self.robot.lead.base)

    def to_base(self, world_points: Vec) -> Vec:
        pos, rot = self.base_frame()
        return (np.asarray(world_points) - pos) @ rot

    def _imu_twist(self) -> tuple[Vec, Vec]:
        s = p.getLinkState(self.robot.body, self.robot.lead.imu, computeLinkVelocity=True,
                           computeForwardKinematics=True, physicsClientId=self.client)
        return np.asarray(s[6], dtype=float), np.asarray(s[7], dtype=float)

    # -- truth ------------------------------------------------------------------------------------------
    def joints(self) -> JointsTruth:
        theta = np.array(linkage.angles(self.client, self.robot.lead))
        joints = self.desc.linkage.joints
        raw = np.array([j.raw_from_theta(float(q)) for j, q in zip(joints, theta, strict=True)])
        return JointsTruth(self.t, theta, raw)

    def imu(self) -> ImuTruth:
        """Specific force from the IMU link's velocity differenced over the last step."""
        pos, rot = self.robot.link_frame(self.robot.lead.imu)
        _, omega = self._imu_twist()
        f_world = self._imu_accel + np.array([0.0, 0.0, GRAVITY])
        return ImuTruth(self.t, rot.T @ f_world, rot.T @ omega, rot, pos)

    def wheels(self) -> WheelsTruth:
        left, right = self.robot.wheel_states()
        return WheelsTruth(self.t, left, right)

    def pose(self) -> PoseTruth:
        pos, rot = self.robot.pose()
        lin, ang = self.robot.twist()
        sg = pos + rot @ self.desc.stargazer.xyz
        return PoseTruth(self.t, float(pos[0]), float(pos[1]), math.atan2(rot[1, 0], rot[0, 0]), pos, rot,
                         lin, ang, sg)

    def laser_rays(self) -> tuple[Vec, Vec]:
        """World origin and unit directions of the 1081 laser rays (the scan plane is the robot's)."""
        pos, rot = self.robot.pose()
        return pos + rot @ self.desc.laser.xyz, planar_directions(sensors.laser_angles(), rot)

    def scene(self) -> Scene:
        """The ray caster's scene with every moving body where it is now (synced once per time step)."""
        if self._scene is None:
            self._scene = WorldScene(self.client, self.lab, self.robot, self.user)
        elif self._scene_t != self.t:
            self._scene.sync()
        self._scene_t = self.t
        return self._scene.scene

    def laser(self) -> LaserTruth:
        origin, dirs = self.laser_rays()
        scene = self.scene()
        # Every ray lies in the robot's x-y plane: only what crosses that plane can be hit.
        in_plane = scene.crossing(origin, self.robot.pose()[1][:, 2])
        ranges = scene.cast(origin, dirs, sensors.LASER_RANGE, in_plane)
        return LaserTruth(self.t, sensors.laser_angles(), ranges)

    def camera(self) -> tuple[Vec, Vec]:
        """The Kinect's optical frame in the world: centre and 3x3 rotation (optical -> world)."""
        pos, rot = self.base_frame()
        k = self.desc.kinect
        return pos + rot @ k.translation, rot @ k.rotation

    def depth(self, width: int = 320, height: int = 240) -> DepthTruth:
        """The Kinect's true depth image (Kinect v1 intrinsics, 58.5 x 45.6 deg)."""
        k = Intrinsics.kinect_v1(width, height)
        origin, rot = self.camera()
        depth = self.scene().depth_image(rot, origin, k, sensors.KINECT_RANGE)
        return DepthTruth(self.t, depth.astype(np.float32), k.fx, k.fy, k.cx, k.cy)

    def skeleton(self) -> SkeletonTruth:
        world = self.user.skeleton(self.t)
        joints = [f.name for f in dataclasses.fields(SkeletonTruth) if f.name != "t"]
        return SkeletonTruth(self.t, *self.to_base(np.array([getattr(world, n) for n in joints])))

    def in_view(self, world_points: Vec, near: float, far: float) -> bool:
        """Whether every point is inside the Kinect's picture (58.5 x 45.6 deg) with its depth along the
        optical axis in [near, far] (m)."""
        origin, rot = self.camera()
        cam = (np.asarray(world_points, dtype=float).reshape(-1, 3) - origin) @ rot
        k = Intrinsics.kinect_v1()
        x, y, z = cam[:, 0], cam[:, 1], cam[:, 2]
        inside = ((z >= near) & (z <= far) & (np.abs(x) <= z * k.cx / k.fx)
                  & (np.abs(y) <= z * k.cy / k.fy))
        return bool(np.all(inside))

    def user_truth(self, near: float, far: float) -> UserTruth:
        """The user now; `near`, `far`: the Kinect's depth range (m)."""
        world = self.user.skeleton(self.t)
        joints = np.array([world.left_shoulder, world.right_shoulder, world.torso])
        in_base = self.to_base(joints)
        u = self.user
        return UserTruth(self.t, float(u.position[0]), float(u.position[1]), u.heading,
                         float(np.linalg.norm(u.velocity)), float(np.linalg.norm(in_base.sum(axis=0))) / 3.0,
                         self.in_view(joints, near, far), bool(u.command.grip), world.torso)

    def handle_error(self) -> float:
        """Distance from the gripping hand to the grip point on the handle (m)."""
        pos, _ = self.robot.link_frame(self.robot.lead.imu)
        return float(np.linalg.norm(pos - self.user.hand))
