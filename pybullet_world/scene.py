"""The ray caster's scene of the world, kept in step with the pybullet bodies.

The lab's primitives are added once; the robot's links (as seen: a wheel is a cylinder here though it
rolls as a ball), the linkage and the user's segments are re-placed from pybullet's poses before each
frame, all at once in one compiled loop (one primitive at a time through the Scene's setters cost over
1 ms per frame, numpy array arithmetic 0.2 ms).
"""

from __future__ import annotations

import numba
import numpy as np
import pybullet as p
from numpy.typing import NDArray

from pybullet_world import raycast
from pybullet_world.lab import Lab
from pybullet_world.robot import Robot
from pybullet_world.rotations import from_rpy, rz
from pybullet_world.urdf import Shape
from pybullet_world.user import Person

Vec = NDArray[np.float64]


def quat_matrices(q: Vec) -> Vec:
    """(N, 3, 3) rotations of (N, 4) pybullet (x, y, z, w) quaternions."""
    x, y, z, w = q.T
    m = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
                  2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                  2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=1)
    return m.reshape(-1, 3, 3)


class SyncedScene(raycast.Scene):
    """A Scene whose moving primitives are all re-placed in one call."""

    def set_rows(self, handles: NDArray[np.int64], rows: Vec, bounds: Vec) -> None:
        """Rows in raycast's packed layouts, with their axis-aligned bounds (lo, hi), for `handles`."""
        self._rows[handles] = rows
        self._bounds[handles] = bounds


def _placeholder(scene: raycast.Scene, shape: Shape) -> int:
    z = np.zeros(3)
    if shape.kind == "box":
        return scene.add_box(z, np.asarray(shape.size) / 2)
    if shape.kind == "sphere":
        return scene.add_sphere(z, shape.size[0])
    add = scene.add_capsule if shape.kind == "capsule" else scene.add_cylinder
    return add(z, np.array([0.0, 0.0, shape.size[1]]), shape.size[0])


class WorldScene:
    def __init__(self, client: int, lab: Lab, robot: Robot, user: Person) -> None:
        self.client, self.robot, self.user = client, robot, user
        s = self.scene = SyncedScene()
        s.add_box(lab.room.center, lab.room.half)
        for box in lab.bumps:
            s.add_box(box.center, box.half, rz(box.yaw))
        for c in lab.cylinders:
            s.add_cylinder((c.x, c.y, 0.0), (c.x, c.y, c.height), c.radius)
        index = {p.getJointInfo(robot.body, i, physicsClientId=client)[12].decode(): i
                 for i in range(p.getNumJoints(robot.body, physicsClientId=client))}
        # Sec. 3.1 puts the Kinect's pinhole at the linkage base, so the first link (within 5 cm of it)
        # would be inside the Kinect's housing: it is left out of what the sensors see.
        housed = f"lead_{robot.desc.linkage.joints[0].name}"
        robot_shapes = [(index.get(name, -1), shape)
                        for name, shapes in robot.visuals.items() if name != housed for shape in shapes]
        self._links = sorted({link for link, _ in robot_shapes if link >= 0})
        self._user_bodies = list(user.bodies.values())
        # Each moving primitive's frame, an index into _frames(): 0 the chassis (the base), 1 + i the robot
        # link _links[i], then the user's segment bodies in order.
        shapes = [shape for _, shape in robot_shapes] + [user.shapes[n] for n in user.bodies]
        self._frame = np.array([self._links.index(k) + 1 if k >= 0 else 0 for k, _ in robot_shapes]
                               + [1 + len(self._links) + i for i in range(len(self._user_bodies))])
        self._handles = np.array([_placeholder(s, shape) for shape in shapes], dtype=np.int64)
        self._offset = np.array([shape.xyz for shape in shapes], dtype=float)
        self._rot = np.array([from_rpy(*shape.rpy) for shape in shapes])
        codes = {"box": raycast.BOX, "sphere": raycast.SPHERE, "capsule": raycast.CAPSULE,
                 "cylinder": raycast.CYLINDER}
        self._kind = np.array([codes[shape.kind] for shape in shapes], dtype=np.int64)
        self._size = np.array([(*shape.size, 0.0, 0.0)[:3] for shape in shapes], dtype=float)
        self.sync()

    def _frames(self) -> tuple[Vec, Vec]:
        c = self.client
        base = p.getBasePositionAndOrientation(self.robot.body, physicsClientId=c)
        links = p.getLinkStates(self.robot.body, self._links, computeForwardKinematics=True,
                                physicsClientId=c)
        users = [p.getBasePositionAndOrientation(b, physicsClientId=c) for b in self._user_bodies]
        # The chassis is the base, its centre of mass at its link origin (robot.py).
        pos = np.array([base[0], *(s[4] for s in links), *(u[0] for u in users)])
        orn = np.array([base[1], *(s[5] for s in links), *(u[1] for u in users)])
        return pos, quat_matrices(orn)

    def sync(self) -> None:
        """Move the robot, linkage and user primitives to the bodies' current poses."""
        self.user.pose_body()
        pos, rot = self._frames()
        rows = np.zeros((len(self._handles), 15))
        bounds = np.empty((len(self._handles), 6))
        _place(pos, rot, self._frame, self._offset, self._rot, self._kind, self._size, rows, bounds)
        self.scene.set_rows(self._handles, rows, bounds)


@numba.njit(cache=True)
def _place(pos: Vec, rot: Vec, frame: NDArray[np.int64], offset: Vec, local: Vec, kind: NDArray[np.int64],
           size: Vec, rows: Vec, bounds: Vec) -> None:
    """Each primitive's row (raycast's packed layouts) and bounds from its frame's pose."""
    for j in range(len(frame)):
        f = frame[j]
        r = rot[f] @ local[j]
        c = pos[f] + rot[f] @ offset[j]
        k = kind[j]
        if k == raycast.BOX:
            half = size[j] / 2
            rows[j, :3], rows[j, 3:6], rows[j, 6:15] = c, half, r.ravel()
            reach = np.abs(r) @ half
            bounds[j, :3], bounds[j, 3:] = c - reach, c + reach
        elif k == raycast.SPHERE:
            rows[j, :3], rows[j, 3] = c, size[j, 0]
            bounds[j, :3], bounds[j, 3:] = c - size[j, 0], c + size[j, 0]
        else:  # capsule (length between the cap centres, as pybullet's) or capped cylinder
            axis = r[:, 2] * (size[j, 1] / 2)
            a, b, radius = c - axis, c + axis, size[j, 0]
            rows[j, :3], rows[j, 3:6], rows[j, 6] = a, b, radius
            if k == raycast.CYLINDER:  # its discs reach radius * sqrt(1 - axis_i^2) along axis i
                u = r[:, 2]
                reach = radius * np.sqrt(np.maximum(1.0 - u * u, 0.0))
            else:
                reach = np.full(3, radius)
            bounds[j, :3], bounds[j, 3:] = np.minimum(a, b) - reach, np.maximum(a, b) + reach
