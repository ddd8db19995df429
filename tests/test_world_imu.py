"""The handle IMU's truth: gravity at rest, the body's rate when spinning, centripetal force."""

from __future__ import annotations

import math

import numpy as np
from world_helpers import LET_GO, drive, hold_linkage, world

from pybullet_world.world import World


def test_at_rest_the_imu_feels_gravity_upwards() -> None:
    with world() as w:  # the user stands still holding the handle, the drives hold the robot
        servo = drive(w, 0.0, 0.0, 2.0)
        forces, rates = [], []

        def sample(w: World) -> None:
            imu = w.imu()
            forces.append(imu.rotation @ imu.specific_force)
            rates.append(imu.angular_rate)

        drive(w, 0.0, 0.0, 0.5, servo, sample)
        imu = w.imu()
        assert np.allclose(np.mean(forces, axis=0), [0.0, 0.0, 9.81], atol=0.03)
        assert np.allclose(np.mean(rates, axis=0), 0.0, atol=0.01)
        # In its own frame the reading is gravity rotated in: C^T (0, 0, g).
        assert np.allclose(imu.specific_force, imu.rotation.T @ [0.0, 0.0, 9.81], atol=0.2)
        assert np.allclose(imu.rotation @ imu.rotation.T, np.eye(3), atol=1e-6)


def test_spinning_in_place_gives_the_turn_rate_and_the_centripetal_force() -> None:
    with world(LET_GO) as w:
        hold_linkage(w)
        servo = drive(w, 0.0, 1.0, 3.0)
        yaw0, t0 = w.pose().yaw, w.t
        unwrapped, rates, forces, radii = 0.0, [], [], []
        last = yaw0

        def sample(w: World) -> None:
            nonlocal unwrapped, last
            pose, imu = w.pose(), w.imu()
            unwrapped += math.remainder(pose.yaw - last, 2 * math.pi)
            last = pose.yaw
            rates.append(imu.rotation @ imu.angular_rate)
            forces.append(imu.rotation @ imu.specific_force)
            radii.append((imu.position - pose.position)[:2])

        drive(w, 0.0, 1.0, 2.0, servo, sample)
        rate = unwrapped / (w.t - t0)  # the known rate: from the pose alone
        assert 0.9 < rate < 1.1
        assert np.allclose(np.mean(rates, axis=0), [0.0, 0.0, rate], atol=0.01 * rate)
        centripetal = -rate**2 * np.array(radii)
        assert np.allclose(np.mean(forces, axis=0)[2], 9.81, atol=0.05)
        err = np.array(forces)[:, :2] - centripetal
        assert np.linalg.norm(err.mean(axis=0)) < 0.05
        assert np.linalg.norm(centripetal, axis=1).min() > 0.3  # a force worth testing
