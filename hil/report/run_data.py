"""What a report draws, read from a recording: the run's metadata, the core's cycles, the robot's and the
user's truth and the scene (docs/report.md lists the topics). A recording cut short is read up to its cut,
and says so. Only the topics a figure needs are parsed: depth images and bytes on the wires are skipped."""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import struct
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from mcap.exceptions import McapError
from mcap.records import Channel, DataEnd, Message, Metadata
from mcap.stream_reader import StreamReader
from zstandard import ZstdError

from hil.recording import reader
from hil.recording.writer import recover

ROBOT, USER, SCENE, CYCLE = "/truth/robot", "/truth/user", "/truth/scene", "/core/cycle"
TOPICS = (ROBOT, USER, SCENE, CYCLE)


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
def finished(data: RunData) -> Iterator[Path]:
    """A finished file with what the recording holds: itself, or (cut short) its records up to the cut,
    copied by `recover` into a temporary file, for what reads only finished files (a scenario's verdict)."""
    if not data.cut_short:
        yield data.path
        return
    with tempfile.TemporaryDirectory(prefix="lead-hil-report-") as tmp:
        whole = Path(tmp) / data.path.name
        recover(data.path, whole)
        yield whole


def load(path: Path) -> RunData:
    """The run's data; a recording cut short up to its cut. Raises reader.RecordingError for a file that is
    not an MCAP recording or is damaged before its end, OSError for one that cannot be read."""
    try:
        reader.check(path)
        data = RunData(path)
    except reader.CutShort:
        data = RunData(path, cut_short=True)
    try:
        _read(data)
    # bytes damaged: a record's header (ValueError: text that is not UTF-8; struct.error: a field cut;
    # OverflowError: a size beyond any buffer), a chunk's compressed bytes (ZstdError) or contents
    # (McapError: its CRC), or (EOFError) a file's cut
    except (McapError, EOFError, ValueError, struct.error, OverflowError, ZstdError) as exc:
        if not data.cut_short:
            raise reader.RecordingError(f"damaged ({type(exc).__name__}: {exc})") from exc
    return data


def _read(data: RunData) -> None:
    """In the order written, as far as the file goes (streamed: a file cut short has no index to seek by)."""
    topics: dict[int, str] = {}
    with _Bounded(io.FileIO(data.path)) as f:
        stream = StreamReader(f, emit_chunks=False, validate_crcs=True, record_size_limit=f.size)
        for record in stream.records:
            if isinstance(record, DataEnd):
                return  # the summary that follows indexes what was read
            if isinstance(record, Channel):
                topics[record.id] = record.topic
            elif isinstance(record, Metadata):
                data.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Message) and topics.get(record.channel_id) in TOPICS:
                _message(data, topics[record.channel_id], record)


class _Bounded(io.BufferedReader):
    """A file that never reads past its end: a length damaged inside a record (the reader reads a chunk's
    data by its own length field) reads what is left, and fails as a cut, instead of allocating its value."""

    def __init__(self, raw: io.FileIO) -> None:
        super().__init__(raw)
        self.size = os.fstat(raw.fileno()).st_size

    def read(self, n: int | None = -1) -> bytes:
        if n is None or n < 0:
            return super().read()
        return super().read(min(n, max(0, self.size - self.tell())))


def _message(data: RunData, topic: str, message: Message) -> None:
    data.messages += 1
    t = message.log_time / 1e9
    if topic == ROBOT:
        pose = PoseInFrame()
        pose.ParseFromString(message.data)
        data.robot.append((t, pose.pose.position.x, pose.pose.position.y))
    elif topic == USER:
        data.user.append({**json.loads(message.data), "t": t})
    elif topic == SCENE:
        data.scene = json.loads(message.data)
    else:
        data.cycles.append(json.loads(message.data))


def number(value: Any) -> float:
    """A recorded number, NaN where the record has none (null, absent)."""
    return math.nan if value is None else float(value)
