"""What a report draws, read from a recording: the run's metadata, the core's cycles, the robot's and the
user's truth and the scene (docs/report.md lists the topics). A recording cut short is read up to its cut
through `hil.recording.writer.recover` (into a temporary file), and says so.

Only the topics a figure needs are parsed: depth images and bytes on the wires are skipped."""

from __future__ import annotations

import contextlib
import json
import math
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from mcap.exceptions import McapError
from mcap.reader import make_reader
from zstandard import ZstdError

from hil.recording import reader
from hil.recording.writer import recover

ROBOT, USER, SCENE, CYCLE = "/truth/robot", "/truth/user", "/truth/scene", "/core/cycle"


@dataclass
class RunData:
    path: Path  # the recording as given
    cut_short: bool = False  # the file ends early: its run was killed before it finished it
    messages: int = 0  # messages read (of the topics below)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    robot: list[tuple[float, float, float]] = field(default_factory=list)  # /truth/robot: t, x, y
    user: list[dict[str, Any]] = field(default_factory=list)  # /truth/user, each with its log time "t"
    scene: dict[str, Any] | None = None  # /truth/scene
    cycles: list[dict[str, Any]] = field(default_factory=list)  # /core/cycle

    @property
    def run(self) -> dict[str, str]:
        """The "run" metadata (scenario, seed, clock, emulated; the navigation's mode, waypoints, laps)."""
        return self.metadata.get("run", {})

    @property
    def scenario(self) -> str | None:
        return self.run.get("scenario")

    @property
    def waypoints(self) -> list[tuple[float, float]] | None:
        """The scenario's waypoints (world m) as the run recorded them; None if it did not."""
        text = self.run.get("waypoints")
        if text is None:
            return None
        return [(float(x), float(y)) for x, y in json.loads(text)]


@contextlib.contextmanager
def finished(path: Path) -> Iterator[tuple[Path, bool]]:
    """A finished file with what `path` holds (`path` itself, or its records up to the cut), and whether
    `path` was cut short.
    Raises reader.RecordingError for a file that is not an MCAP recording, OSError for one not readable."""
    try:
        reader.check(path)
    except reader.CutShort:
        with tempfile.TemporaryDirectory(prefix="lead-hil-report-") as tmp:
            whole = Path(tmp) / path.name
            recover(path, whole)
            yield whole, True
        return
    yield path, False


def load(path: Path, whole: Path, cut_short: bool) -> RunData:
    """The run's data from `whole` (a finished file: see `finished`), as the recording `path`."""
    data = RunData(path, cut_short)
    try:
        _read(whole, data)
    # bytes damaged inside a file: a record's header (ValueError: a bad length, text that is not UTF-8), a
    # chunk's compressed bytes (ZstdError) or its contents (McapError: the CRC)
    except (McapError, EOFError, ValueError, ZstdError) as exc:
        raise reader.RecordingError(f"damaged ({type(exc).__name__}: {exc})") from exc
    return data


def _read(whole: Path, data: RunData) -> None:
    with whole.open("rb") as f:
        mcap = make_reader(f, validate_crcs=True)
        for record in mcap.iter_metadata():
            data.metadata[record.name] = dict(record.metadata)
        for _, channel, message in mcap.iter_messages(topics=[ROBOT, USER, SCENE, CYCLE]):
            data.messages += 1
            t = message.log_time / 1e9
            if channel.topic == ROBOT:
                pose = PoseInFrame()
                pose.ParseFromString(message.data)
                data.robot.append((t, pose.pose.position.x, pose.pose.position.y))
            elif channel.topic == USER:
                data.user.append({**json.loads(message.data), "t": t})
            elif channel.topic == SCENE:
                data.scene = json.loads(message.data)
            else:
                data.cycles.append(json.loads(message.data))


def number(value: Any) -> float:
    """A recorded number, NaN where the record has none (null, absent)."""
    return math.nan if value is None else float(value)
