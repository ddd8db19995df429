"""A run's recording read into the time series its metrics are computed from: the world's truth (robot,
user, scene), the core's cycles and events, the faults acted on the run, the run's metadata. A
recording cut short (its run killed before the summary was written) reads up to its last whole
record, and says so (`cut_short`).

Topics as /work/contract.md and docs/scenarios.md give them; a topic the recording lacks is None here
(recordings older than /truth/user, /truth/scene or the cycles' `navigation` hold none)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from mcap.records import Channel, Message, Metadata
from numpy.typing import NDArray

from hil.recording import reader
from hil.recording.whole_records import whole_records

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class RobotTrack:
    """/truth/robot: the robot's pose in the world (m, rad), at the control rate."""

    t: FloatArray
    x: FloatArray
    y: FloatArray
    yaw: FloatArray  # unwrapped


@dataclass(frozen=True)
class UserTrack:
    """/truth/user: `distance` is eq. 21 on the true joints (what O_D should read); `in_view` says
    whether both shoulders and the torso were inside the Kinect's field of view and range."""

    t: FloatArray
    x: FloatArray
    y: FloatArray
    distance: FloatArray
    in_view: BoolArray


@dataclass(frozen=True)
class Scene:
    """/truth/scene: the room's inside [0, w] x [0, h], the cylinders (x, y, r), the robot's radius."""

    room: tuple[float, float]
    cylinders: tuple[tuple[float, float, float], ...]
    robot_radius: float | None


@dataclass
class Series:
    path: Path
    cut_short: bool
    run: dict[str, str] = field(default_factory=dict)  # the metadata record "run"
    robot: RobotTrack | None = None
    user: UserTrack | None = None
    scene: Scene | None = None
    cycles: list[dict[str, Any]] = field(default_factory=list)  # /core/cycle, in time order
    events: list[dict[str, Any]] = field(default_factory=list)  # /core/event
    joints: tuple[FloatArray, FloatArray] | None = None  # /truth/state: t and the linkage's true angles
    faults: list[dict[str, Any]] = field(default_factory=list)  # /faults/event (with its rig time "t")

    @property
    def seed(self) -> int:
        return int(self.run.get("seed", "0"))

    @property
    def start(self) -> float | None:
        """When the scenario began: the core's first cycle, else the first truth sample."""
        cycling = next((e for e in self.events if e.get("event") == "cycling"), None)
        if cycling is not None:
            return float(cycling["first"])
        if self.cycles:
            return float(self.cycles[0]["t"])
        return None if self.robot is None or not len(self.robot.t) else float(self.robot.t[0])


def _yaw(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def read(path: str | Path) -> Series:
    """Raises hil.recording.reader.RecordingError for a file that is not an MCAP recording at all."""
    try:
        reader.check(path)
        cut = False
    except reader.CutShort:
        cut = True
    s = Series(Path(path), cut)
    topics: dict[int, str] = {}
    robot: list[tuple[float, float, float, float]] = []
    user: list[dict[str, Any]] = []
    state: list[tuple[float, list[float]]] = []
    with open(path, "rb") as f:
        for record in whole_records(f):
            if isinstance(record, Channel):
                topics[record.id] = record.topic
            elif isinstance(record, Metadata):
                if record.name == "run":
                    s.run = dict(record.metadata)
            elif isinstance(record, Message):
                topic, t = topics.get(record.channel_id), record.log_time / 1e9
                if topic == "/truth/robot":
                    pose = PoseInFrame()
                    pose.ParseFromString(record.data)
                    robot.append((t, pose.pose.position.x, pose.pose.position.y, _yaw(pose.pose.orientation)))
                elif topic == "/truth/user":
                    user.append({"t": t, **json.loads(record.data)})
                elif topic == "/truth/scene":
                    d = json.loads(record.data)
                    s.scene = Scene((float(d["room"][0]), float(d["room"][1])),
                                    tuple((float(x), float(y), float(r)) for x, y, r in d["cylinders"]),
                                    None if d.get("robot_radius") is None else float(d["robot_radius"]))
                elif topic == "/truth/state":
                    state.append((t, json.loads(record.data)["theta"]))
                elif topic == "/core/cycle":
                    s.cycles.append(json.loads(record.data))
                elif topic == "/core/event":
                    s.events.append(json.loads(record.data))
                elif topic == "/faults/event":
                    s.faults.append({"t": t, **json.loads(record.data)})
    if robot:
        robot.sort()
        a = np.array(robot, dtype=float)
        s.robot = RobotTrack(a[:, 0], a[:, 1], a[:, 2], np.unwrap(a[:, 3]))
    if user:
        user.sort(key=lambda u: u["t"])
        ut, ux, uy = (np.array([u[k] for u in user], dtype=float) for k in ("t", "x", "y"))
        distance = np.array([np.nan if u["distance"] is None else u["distance"] for u in user], dtype=float)
        s.user = UserTrack(ut, ux, uy, distance, np.array([bool(u["in_view"]) for u in user]))
    if state:
        state.sort(key=lambda x: x[0])
        s.joints = (np.array([t for t, _ in state]), np.array([th for _, th in state], dtype=float))
    s.cycles.sort(key=lambda c: c["k"])
    return s
