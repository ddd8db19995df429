"""The user as the Kinect sees them: an articulated body of capsules, a box and a sphere, with the
ground-truth joints a skeleton tracker reports (head, shoulders, torso), and scripted test sequences.

The body's own frame: x forward (the way the person faces), y to their left, z up, origin on the floor
between the feet. Dimensions are an adult's (1.70 m tall, 0.36 m between shoulder joints). Joint
definitions, as NiTE's: shoulders at the centre of the shoulder joint, torso at the middle of the spine
(between the hips' centre and the neck's base), head at the centre of the head.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from pybullet_world.raycast import Intrinsics, Scene

F64 = NDArray[np.float64]

HIP_Z = 0.95
NECK_Z = 1.42
SHOULDER_Z = 1.40
SHOULDER_Y = 0.18
HEAD_Z = 1.60
HEAD_R = 0.11
TORSO_HALF = (0.11, 0.17, (NECK_Z - HIP_Z + 0.03) / 2)  # depth, width, height half extents
SHOULDER_R = 0.06  # the rounded shoulders: a capsule between the shoulder joints
UPPER_ARM, FOREARM, ARM_R = 0.30, 0.27, 0.045
THIGH, SHIN, LEG_R = 0.45, 0.45, 0.065
ABDUCTION = math.radians(10.0)  # arms hang just clear of the torso


@dataclass(frozen=True)
class Pose:
    """Where the person is and what their limbs do, in the scene frame (z up, floor at floor_z)."""

    x: float
    y: float
    yaw: float  # rad: the direction the person faces, about z
    floor_z: float
    gait: float = 0.0  # rad: walking phase (legs and arms swing with it)
    stride: float = 0.0  # rad: leg swing amplitude (0 = standing)
    arm_swing: float = 0.0  # rad: arm swing amplitude
    reach: F64 | None = None  # a point the right hand holds (the lead's handle), or None


@dataclass(frozen=True)
class Joints:
    head: F64
    left_shoulder: F64
    right_shoulder: F64
    torso: F64


@dataclass
class Body:
    """Scene primitives of one person, moved by `set_pose`."""

    scene: Scene
    handles: dict[str, int] = field(default_factory=dict)

    @classmethod
    def add_to(cls, scene: Scene, pose: Pose) -> Body:
        body = cls(scene)
        for name, (kind, args) in _parts(pose).items():
            body.handles[name] = getattr(scene, f"add_{kind}")(*args)
        return body

    def set_pose(self, pose: Pose) -> None:
        for name, (kind, args) in _parts(pose).items():
            getattr(self.scene, f"set_{kind}")(self.handles[name], *args)


def _frame(pose: Pose) -> tuple[F64, F64]:
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), np.array([pose.x, pose.y, pose.floor_z])


def _to_scene(pose: Pose, local: F64) -> F64:
    r, t = _frame(pose)
    return np.asarray(r @ local + t, dtype=np.float64)


def joints(pose: Pose) -> Joints:
    """The ground truth a tracker should report for this pose (scene frame)."""
    return Joints(
        head=_to_scene(pose, np.array([0.0, 0.0, HEAD_Z])),
        left_shoulder=_to_scene(pose, np.array([0.0, SHOULDER_Y, SHOULDER_Z])),
        right_shoulder=_to_scene(pose, np.array([0.0, -SHOULDER_Y, SHOULDER_Z])),
        torso=_to_scene(pose, np.array([0.0, 0.0, (HIP_Z + NECK_Z) / 2])),
    )


def _limb(root: F64, swing: float, side: float, lengths: tuple[float, float], bend: float) -> list[F64]:
    """Root, middle and end of a two-segment limb hanging down, swung `swing` about the body's y axis."""
    down = np.array([math.sin(swing), side * math.sin(ABDUCTION), -math.cos(swing)])
    down /= np.linalg.norm(down)
    mid = root + lengths[0] * down
    lower = np.array([math.sin(swing + bend), down[1], -math.cos(swing + bend)])
    lower /= np.linalg.norm(lower)
    return [root, mid, mid + lengths[1] * lower]


def _reach(root: F64, target: F64) -> list[F64]:
    """A two-segment arm from root towards target (the elbow bent outwards and down)."""
    span = target - root
    dist = float(np.linalg.norm(span))
    total = UPPER_ARM + FOREARM
    if dist >= total:
        end = root + span / dist * total
        return [root, root + span / dist * UPPER_ARM, end]
    along = (UPPER_ARM**2 - FOREARM**2 + dist**2) / (2 * dist)
    h = math.sqrt(max(UPPER_ARM**2 - along**2, 0.0))
    axis = span / dist
    bend = np.cross(axis, np.array([0.0, 0.0, 1.0]))
    bend = bend / (np.linalg.norm(bend) or 1.0) - np.array([0.0, 0.0, 1.0])
    bend -= axis * float(bend @ axis)
    bend /= np.linalg.norm(bend)
    return [root, root + axis * along + bend * h, target]


def _parts(pose: Pose) -> dict[str, tuple[str, tuple[object, ...]]]:
    r, _ = _frame(pose)

    def to(p: F64 | list[float]) -> F64:
        return _to_scene(pose, np.asarray(p, float))
    parts: dict[str, tuple[str, tuple[object, ...]]] = {
        "torso": ("box", (to([0.0, 0.0, (HIP_Z - 0.03 + NECK_Z) / 2]), TORSO_HALF, r)),
        "shoulders": ("capsule", (to([0.0, SHOULDER_Y, SHOULDER_Z]), to([0.0, -SHOULDER_Y, SHOULDER_Z]),
                                  SHOULDER_R)),
        "neck": ("capsule", (to([0.0, 0.0, NECK_Z - 0.02]), to([0.0, 0.0, HEAD_Z - 0.08]), 0.05)),
        "head": ("sphere", (to([0.0, 0.0, HEAD_Z]), HEAD_R)),
    }
    for side, name in ((1.0, "left"), (-1.0, "right")):
        phase = side * math.sin(pose.gait)
        shoulder = np.array([0.0, side * SHOULDER_Y, SHOULDER_Z])
        if name == "right" and pose.reach is not None:
            rr, t = _frame(pose)
            target_local = rr.T @ (np.asarray(pose.reach, float) - t)
            arm = _reach(shoulder, target_local)
        else:
            arm = _limb(shoulder, -phase * pose.arm_swing, side, (UPPER_ARM, FOREARM), 0.3)
        leg = _limb(np.array([0.0, side * 0.09, HIP_Z]), phase * pose.stride, side * 0.3, (THIGH, SHIN), -0.2)
        parts[f"{name}_upper_arm"] = ("capsule", (to(arm[0]), to(arm[1]), ARM_R))
        parts[f"{name}_forearm"] = ("capsule", (to(arm[1]), to(arm[2]), ARM_R * 0.85))
        parts[f"{name}_thigh"] = ("capsule", (to(leg[0]), to(leg[1]), LEG_R))
        parts[f"{name}_shin"] = ("capsule", (to(leg[1]), to(leg[2]), LEG_R * 0.8))
    return parts


# --- test sequences, in the linkage base frame (x forward, y left, z up; the Kinect looks back) -------


@dataclass(frozen=True)
class Frame:
    t: float
    depth: F64  # true depth (m) at the sequence's intrinsics; inf = no return
    truth: Joints  # in the base frame


@dataclass(frozen=True)
class Sequence:
    name: str
    poses: list[Pose]
    # things between the user and the camera: (Scene.add_<kind>, arguments)
    obstacles: tuple[tuple[str, tuple[object, ...]], ...] = ()


def sequences(floor_z: float, fps: float = 30.0, seconds: float = 2.0) -> list[Sequence]:
    """The tracker's test set: the user behind the robot at 0.6-1.5 m, facing it."""
    n = round(fps * seconds)
    ts = np.arange(n) / fps
    handle = np.array([-0.35, -0.15, -0.15])  # where the right hand holds the lead (base frame)

    def walk(t: float) -> Pose:
        d = 1.05 + 0.45 * math.sin(2 * math.pi * t / seconds)  # 0.6-1.5 m
        return Pose(-d, 0.1 * math.sin(math.pi * t), 0.0, floor_z, gait=2 * math.pi * 1.8 * t,
                    stride=0.35, arm_swing=0.4)

    def turn(t: float) -> Pose:
        yaw = math.radians(45.0) * math.sin(2 * math.pi * t / seconds)
        return Pose(-1.0, 0.0, yaw, floor_z, arm_swing=0.0)

    def lead(t: float) -> Pose:
        return Pose(-0.85 - 0.1 * math.sin(2 * math.pi * t / seconds), 0.05, 0.0, floor_z,
                    gait=2 * math.pi * 1.5 * t, stride=0.25, arm_swing=0.3, reach=handle)

    def aside(t: float) -> Pose:
        return Pose(-1.3, -0.35 + 0.7 * t / seconds, 0.0, floor_z, arm_swing=0.0)

    return [
        Sequence("walking", [walk(t) for t in ts]),
        Sequence("turning", [turn(t) for t in ts]),
        Sequence("holding the lead", [lead(t) for t in ts]),
        Sequence("partly occluded", [aside(t) for t in ts],  # passing behind a pole
                 obstacles=(("cylinder", ([-0.8, 0.0, floor_z], [-0.8, 0.0, floor_z + 2.0], 0.05)),)),
    ]


def room(scene: Scene, floor_z: float) -> None:
    """A floor and a back wall 3.5 m behind the robot, as in a corridor."""
    scene.add_plane([0.0, 0.0, floor_z], [0.0, 0.0, 1.0])
    scene.add_plane([-3.5, 0.0, 0.0], [1.0, 0.0, 0.0])


def render(seq: Sequence, rotation: F64, translation: F64, k: Intrinsics,
           fps: float = 30.0) -> Iterator[Frame]:
    """Each pose of `seq` as a true depth image from the camera at (rotation, translation), base frame."""
    scene = Scene()
    floor_z = seq.poses[0].floor_z
    room(scene, floor_z)
    for kind, args in seq.obstacles:
        getattr(scene, f"add_{kind}")(*args)
    body = Body.add_to(scene, seq.poses[0])
    for i, pose in enumerate(seq.poses):
        body.set_pose(pose)
        yield Frame(i / fps, scene.depth_image(rotation, translation, k), joints(pose))
