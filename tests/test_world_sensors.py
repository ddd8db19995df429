"""Laser and depth truth: against the lab's geometry worked out here, and against pybullet's own rays."""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest
from world_helpers import LET_GO, drive, world

from pybullet_world import lab, pybullet_rays, sensors
from pybullet_world.raycast import Intrinsics


def circle_range(origin: np.ndarray, direction: np.ndarray, centre: tuple[float, float], r: float) -> float:
    oc = origin - np.asarray(centre)
    b = float(oc @ direction)
    disc = b * b - (float(oc @ oc) - r * r)
    return -b - math.sqrt(disc) if disc >= 0 else math.inf


def test_the_laser_sees_a_cylinder_and_the_walls_at_their_ranges() -> None:
    # The robot at (2, 1.2) facing +y: the cylinder at (2, 2.5) straight ahead of the laser at (2, 1.5).
    with world(LET_GO, start=(2.0, 1.2, math.pi / 2)) as w:
        w.step(2)
        scan = w.laser()
        assert scan.ranges.shape == (1081,)
        assert np.degrees(scan.angles[[0, 540, 1080]]) == pytest.approx([-135.0, 0.0, 135.0])
        pose = w.pose()
        origin = (pose.position + pose.rotation @ w.desc.laser.xyz)[:2]
        seen = 0
        for a, rng in zip(scan.angles, scan.ranges, strict=True):
            d = np.array([math.cos(pose.yaw + a), math.sin(pose.yaw + a)])
            expected = circle_range(origin, d, lab.CYLINDERS[0], lab.CYLINDER_RADIUS)
            if math.isfinite(expected):
                seen += 1
                assert abs(rng - expected) < 0.003
        assert seen > 40  # the 0.5 m cylinder spans about 30 deg at 1 m
        assert abs(scan.ranges[540] - 0.75) < 0.003
        left = scan.ranges[np.argmin(abs(scan.angles - math.pi / 2))]
        right = scan.ranges[np.argmin(abs(scan.angles + math.pi / 2))]
        assert abs(left - origin[0]) < 0.003  # the wall x = 0
        assert abs(right - (lab.ROOM[0] - origin[0])) < 0.003


def test_laser_and_depth_agree_with_pybullets_rays() -> None:
    """A cross-check of the whole synced scene. pybullet's rays are not exact (GJK against its
    cylinders: up to 1.5 cm; its capsules and cylinder rims run wide), so the check is statistical;
    the exact checks are the geometric ones above."""
    with world() as w:
        drive(w, 0.4, 0.2, 1.0)
        # The first link sits in the Kinect's housing (scene.py): hide it from pybullet's rays too.
        pb.setCollisionFilterGroupMask(w.robot.body, w.robot.lead.joints[0], 0, 0, physicsClientId=w.client)
        scan = w.laser()
        origin, dirs = w.laser_rays()
        ref = pybullet_rays.cast(w.client, origin, dirs, sensors.LASER_RANGE)
        # Culling to what crosses the scan plane loses nothing.
        assert np.array_equal(scan.ranges, w.scene().cast(origin, dirs, sensors.LASER_RANGE))
        used = abs(scan.angles) <= math.radians(90)  # beyond, pybullet's wheel is a ball
        diff = abs(scan.ranges[used] - ref[used])
        assert np.median(diff) < 1e-4
        assert np.mean(diff < 0.005) > 0.98

        k = Intrinsics.kinect_v1(160, 120)
        depth = w.depth(160, 120).depth.astype(float)
        centre, rot = w.camera()
        u, v = np.meshgrid(np.arange(k.width), np.arange(k.height))
        rays = np.column_stack([((u - k.cx) / k.fx).ravel(), ((v - k.cy) / k.fy).ravel(), np.ones(u.size)])
        ref = pybullet_rays.cast(w.client, centre, rays @ rot.T, sensors.KINECT_RANGE).reshape(depth.shape)
        diff = abs(depth - ref)
        assert np.median(diff) < 1e-4
        assert np.mean(diff < 0.01) > 0.97


def test_depth_sees_the_users_chest_on_the_optical_axis() -> None:
    with world() as w:
        drive(w, 0.0, 0.0, 0.5)
        for width, height in ((320, 240), (640, 480)):
            frame = w.depth(width, height)
            assert frame.depth.shape == (height, width)
            centre, rot = w.camera()
            axis = rot[:, 2]
            pelvis, heading = w.user.pose["pelvis"]
            forward = heading[:, 0]
            face = pelvis + forward * w.user.shapes["torso"].size[0] / 2  # the chest, facing the robot
            expected = float((face - centre) @ forward / (axis @ forward))
            # kinect_v1's principal point is (w/2, h/2): that pixel looks along the optical axis.
            assert abs(frame.depth[height // 2, width // 2] - expected) < 0.002
            assert (frame.fx, frame.cx) == (Intrinsics.kinect_v1(width, height).fx, width / 2)


def test_the_scan_plane_culling_keeps_what_a_tilted_scanner_sees() -> None:
    """On the rough floor the scan plane tilts: the culled cast still equals the full one."""
    with world(floor="rough", seed=2, start=(1.0, 0.8, 0.0)) as w:
        for _ in range(6):
            drive(w, 0.8, 0.1, 0.25)
            origin, dirs = w.laser_rays()
            assert np.array_equal(w.laser().ranges, w.scene().cast(origin, dirs, sensors.LASER_RANGE))


def test_the_depth_truth_is_the_per_pixel_casters_at_both_kinect_sizes() -> None:
    """The depth renderer's kernels (SIMD loops per primitive kind) against the plain per-ray caster on
    the lab with the user in view: the same pixels hit, the float32 truth within one unit in the last
    place, and the millimetres the Kinect sends (before its noise) identical."""
    with world() as w:
        drive(w, 0.4, 0.1, 0.5)
        centre, rot = w.camera()
        kinds = set(w.scene()._kinds.tolist())
        assert kinds >= {1, 2, 3, 4}  # spheres, capsules, cylinders, boxes: every pixel kernel runs
        for width, height in ((320, 240), (640, 480)):
            k = Intrinsics.kinect_v1(width, height)
            depth = w.depth(width, height).depth
            u, v = np.meshgrid(np.arange(k.width), np.arange(k.height))
            rays = np.column_stack([((u - k.cx) / k.fx).ravel(), ((v - k.cy) / k.fy).ravel(),
                                    np.ones(u.size)])
            ref = w.scene().cast(centre, rays @ rot.T, sensors.KINECT_RANGE).reshape(depth.shape)
            ref32 = ref.astype(np.float32)
            hit = np.isfinite(ref32)
            assert np.array_equal(np.isfinite(depth), hit)
            assert hit.mean() > 0.5
            np.testing.assert_array_max_ulp(depth[hit], ref32[hit], maxulp=1)
            assert np.array_equal(np.round(depth[hit] * 1000.0), np.round(ref32[hit] * 1000.0))
