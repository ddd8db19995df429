"""Depth and laser rendering: pybullet_world.raycast against pybullet's own TinyRenderer and rayTestBatch
on the same lab scene, in the same process. Prints medians (ms) and ratios."""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
from timing import median_ms, no_options

from pybullet_world.raycast import Intrinsics, Scene, planar_directions

CYLINDERS = [(2.0, 2.5), (2.0, 3.5), (3.5, 2.5), (3.5, 3.5)]
ROOM_CENTRE, ROOM_HALF = [2.5, 3.0, 1.25], [3.5, 3.5, 1.25]
USER = [(0.20, 1.0, z) for z in np.linspace(0.1, 1.6, 12)]  # a column of spheres standing in for a user
CAM_T = np.array([1.0, 1.0, 1.05])
CAM_R = np.array([[0.0, -0.173648178, -0.984807753], [1.0, 0.0, 0.0], [0.0, -0.984807753, 0.173648178]])


def analytic_scene() -> Scene:
    s = Scene()
    s.add_box(ROOM_CENTRE, ROOM_HALF)  # seen from inside: floor, ceiling, walls
    for x, y in CYLINDERS:
        s.add_cylinder([x, y, 0.0], [x, y, 2.5], 0.25)
    for c in USER:
        s.add_sphere(c, 0.12)
    return s


def pybullet_scene() -> int:
    cid = pb.connect(pb.DIRECT)
    cx, cy, cz = ROOM_CENTRE
    hx, hy, hz = ROOM_HALF
    walls = [([cx, cy, -0.05], [hx, hy, 0.05]), ([cx, cy, 2.55], [hx, hy, 0.05]),
             ([cx - hx - 0.05, cy, cz], [0.05, hy, hz]), ([cx + hx + 0.05, cy, cz], [0.05, hy, hz]),
             ([cx, cy - hy - 0.05, cz], [hx, 0.05, hz]), ([cx, cy + hy + 0.05, cz], [hx, 0.05, hz])]
    for pos, half in walls:
        pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=cid),
                           pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=cid),
                           basePosition=pos, physicsClientId=cid)
    for x, y in CYLINDERS:
        pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_CYLINDER, radius=0.25, height=2.5,
                                                      physicsClientId=cid),
                           pb.createVisualShape(pb.GEOM_CYLINDER, radius=0.25, length=2.5,
                                                physicsClientId=cid),
                           basePosition=[x, y, 1.25], physicsClientId=cid)
    for c in USER:
        pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_SPHERE, radius=0.12, physicsClientId=cid),
                           pb.createVisualShape(pb.GEOM_SPHERE, radius=0.12, physicsClientId=cid),
                           basePosition=c, physicsClientId=cid)
    return cid


def main() -> None:
    no_options(__doc__)
    scene = analytic_scene()
    cid = pybullet_scene()
    bearings = np.radians(np.arange(-135.0, 135.0 + 1e-9, 0.25))
    laser_o = np.array([1.3, 1.0, 0.3])
    dirs = planar_directions(bearings)
    ours_laser = median_ms(lambda: scene.cast(laser_o, dirs, 30.0), 300)
    starts = np.tile(laser_o, (len(dirs), 1))
    ends = starts + 30.0 * dirs
    theirs_laser = median_ms(lambda: pb.rayTestBatch(starts.tolist(), ends.tolist(), physicsClientId=cid), 50)
    print(f"laser 1081 rays: raycast {ours_laser:.3f} ms, rayTestBatch {theirs_laser:.3f} ms, "
          f"ratio {theirs_laser / ours_laser:.1f}x")
    eye = CAM_T
    target = CAM_T + CAM_R[:, 2]
    up = -CAM_R[:, 1]
    for w, h in ((320, 240), (640, 480)):
        k = Intrinsics.kinect_v1(w, h)
        ours = median_ms(lambda k=k: scene.depth_image(CAM_R, CAM_T, k), 50)
        view = pb.computeViewMatrix(eye.tolist(), target.tolist(), up.tolist())
        proj = pb.computeProjectionMatrixFOV(45.6, w / h, 0.3, 12.0)
        theirs = median_ms(lambda w=w, h=h, view=view, proj=proj: pb.getCameraImage(
            w, h, view, proj, renderer=pb.ER_TINY_RENDERER, physicsClientId=cid), 10)
        print(f"depth {w}x{h}: raycast {ours:.2f} ms, TinyRenderer {theirs:.2f} ms, "
              f"ratio {theirs / ours:.1f}x")
    # agreement on the laser: pybullet's hit fractions against our ranges
    res = pb.rayTestBatch(starts.tolist(), ends.tolist(), physicsClientId=cid)
    theirs_r = np.array([r[2] * 30.0 if r[0] >= 0 else math.inf for r in res])
    ours_r = scene.cast(laser_o, dirs, 30.0)
    both = np.isfinite(theirs_r) & np.isfinite(ours_r)
    print(f"laser agreement: median |diff| {np.median(np.abs(theirs_r[both] - ours_r[both])) * 1e3:.2f} mm "
          f"over {both.sum()} rays")
    pb.disconnect(cid)


if __name__ == "__main__":
    main()
