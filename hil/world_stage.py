"""What the rig runs for a scenario: the pybullet world, with each device of the rig file built on it
(emulated: its emulator on its transport, fed with the world's truth; real: left to the core), and the
world's truth recorded at the control rate. A replay runs a recording's stage instead (hil.replay)."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from core.description import RobotDescription
from core.rotations import matrix_to_quat
from firmware_emulators.kinect import MAX_RANGE, MIN_RANGE
from hil.devices import DEVICES
from hil.devices.base import Build
from hil.recording.writer import Records
from hil.rigfile import RigSpec
from hil.truth_cache import TruthCache
from hil.world_faults import OCCLUDED, USER, Occluder, UserFaults
from pybullet_world import lab
from pybullet_world.policy import UserPolicy
from pybullet_world.traits import Traits
from pybullet_world.world import World


class Stage(Protocol):
    """A world to step (`t`, `dt`, `step()`, `hold()`, `close()`) and the devices built on it."""

    @property
    def world(self) -> Any: ...
    def warm_up(self) -> None: ...
    def build(self, b: Build) -> None: ...
    def record_truth(self, t: float, truth: TruthCache, recorder: Records) -> None: ...


class WorldStage:
    def __init__(self, desc: RobotDescription, spec: RigSpec, policy: UserPolicy) -> None:
        self.spec = spec
        self.user = UserFaults(policy)  # the user's intent, with the grip faults in force
        self.world = World(desc, floor=spec.floor, seed=spec.seed, policy=self.user,
                           traits=Traits.draw(spec.seed, desc.user))  # the seed's user
        self._scene_recorded = False
        self.world.scene()  # built now (and numba's kernels loaded), not inside the first step

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) the ray casting and the Kinect's sensing kernels before
        the first run and the core's start: compiled at their first use, inside its start-up in a fresh
        checkout, they held the rig for seconds while the core's reply timeouts ran out, and in real time
        the first frame (33 ms) made the loop late. Draws from no device's generator."""
        for device in DEVICES.values():
            device.warm_up(self.world)

    def build(self, b: Build) -> None:
        b.actors |= {("grip", USER): self.user, ("kinect.occlusion", OCCLUDED): Occluder(self.world)}
        for name, device in DEVICES.items():
            d = self.spec.devices[name]
            if d.emulated:
                device.build(b, d)
            else:
                device.build_real(b, d)

    def scene(self) -> dict[str, Any]:
        """/truth/scene: the fixed world the metrics and the report need, and who the user is."""
        w = self.world
        return {"room": list(lab.ROOM), "cylinders": [[c.x, c.y, c.radius] for c in w.lab.cylinders],
                "landmarks": [[m.id, m.x, m.y] for m in w.lab.landmarks], "start": list(w.start),
                "robot_radius": w.desc.base.diameter / 2, "user": w.traits.record()}

    def record_truth(self, t: float, truth: TruthCache, recorder: Records) -> None:
        w, rec = self.world, recorder
        if not self._scene_recorded:
            self._scene_recorded = True
            rec.json("/truth/scene", t, self.scene())
        pose = truth.get("pose", w.pose)
        imu = truth.get("imu", w.imu)
        qr = matrix_to_quat([float(v) for v in np.asarray(pose.rotation).ravel()])
        xyzw = (qr[1], qr[2], qr[3], qr[0])
        rec.transform(t, "world", "robot", pose.position, xyzw)
        rec.pose(t, "/truth/robot", "world", pose.position, xyzw)
        joints = truth.get("joints", w.joints)
        wheels = truth.get("wheels", w.wheels)
        rec.json("/truth/state", t, {
            "theta": [float(v) for v in joints.theta],
            "imu": {"specific_force": [float(v) for v in imu.specific_force],
                    "angular_rate": [float(v) for v in imu.angular_rate]},
            "wheels": {side: {"angle": s.angle, "speed": s.speed, "torque": s.torque, "load": s.load}
                       for side, s in (("left", wheels.left), ("right", wheels.right))},
            "robot": {"x": pose.x, "y": pose.y, "yaw": pose.yaw}})
        user = truth.get("user", lambda: w.user_truth(MIN_RANGE, MAX_RANGE))
        rec.json("/truth/user", t, {
            "x": user.x, "y": user.y, "heading": user.heading, "speed": user.speed, "distance": user.distance,
            "in_view": user.in_view, "grip": user.grip, "torso": [float(v) for v in user.torso]})
