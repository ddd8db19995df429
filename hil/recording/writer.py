"""One MCAP file per run: every byte on every port, every CAN frame, depth, truth, telemetry, faults.

The recorder never reads a clock: every record carries the harness time it is given. Foxglove's
well-known schemas (protobuf) are used where they exist; the harness's own records are JSON with a JSON
schema. A run killed outright loses at most its last chunk (`recover` saves the rest).
"""

from __future__ import annotations

import base64
import json
import threading
from collections.abc import Mapping
from pathlib import Path
from typing import Any, BinaryIO, Protocol

import numpy as np
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.LaserScan_pb2 import LaserScan
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from google.protobuf.message import Message
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import register_schema

PROFILE = "lead-hil"
# A run's chunk size (bytes before compression). The writer keeps each chunk's index (1.4 kB) until the
# summary: 256 KiB chunks (14.5 a second at 320x240) grew the recorder's process 6 MB in 4 min, 84 MB
# an hour (bench/bench_soak.py); 4 MiB ones cost a sixteenth of that, and at most 4 MiB (< 1 s) is lost
# if the recorder's process itself is killed.
CHUNK_SIZE = 4 << 20

SERIAL_SCHEMA = {
    "title": "lead_hil.SerialBytes",
    "type": "object",
    "properties": {
        "port": {"type": "string", "description": "device name in the rig (mti, encoders, laser, ...)"},
        "direction": {"enum": ["device_to_host", "host_to_device"]},
        "data": {"type": "string", "contentEncoding": "base64"},
        "written": {"type": "number", "description": "s: when the rig wrote it, if not at its log time"},
    },
}
CAN_SCHEMA = {
    "title": "lead_hil.CanFrame",
    "type": "object",
    "properties": {
        "arbitration_id": {"type": "integer"},
        "is_extended_id": {"type": "boolean"},
        "is_remote_frame": {"type": "boolean"},
        "is_error_frame": {"type": "boolean"},
        "dlc": {"type": "integer"},
        "data": {"type": "string", "contentEncoding": "base64"},
        "channel": {"type": "string"},
        "wire_time": {"type": "number", "description": "seconds the frame occupied the bus"},
    },
}


class Records(Protocol):
    """What the rig's parts record through: a Recorder, or hil.recording.process's RecorderProcess."""

    def json(self, topic: str, t: float, record: Mapping[str, Any],
             schema: Mapping[str, Any] | None = None) -> None: ...
    def serial(self, t: float, port: str, direction: str, data: bytes, *,
               written: float | None = None) -> None: ...
    def can(self, t: float, arbitration_id: int, data: bytes, **flags: Any) -> None: ...
    def depth(self, t: float, topic: str, frame_id: str, depth_mm: np.ndarray) -> None: ...
    def laser_scan(self, t: float, topic: str, frame_id: str, start_angle: float, end_angle: float,
                   ranges: np.ndarray) -> None: ...
    def transform(self, t: float, parent: str, child: str, xyz: Any, quat_xyzw: Any) -> None: ...
    def pose(self, t: float, topic: str, frame_id: str, xyz: Any, quat_xyzw: Any) -> None: ...
    def metadata(self, name: str, data: Mapping[str, str]) -> None: ...
    def finish(self) -> None: ...


def ns(t: float) -> int:
    """Harness seconds -> MCAP nanoseconds."""
    return round(t * 1e9)


class Recorder:
    """Thread-safe MCAP recorder. Topics are registered on first use."""

    def __init__(self, output: str | Path | BinaryIO, *, chunk_size: int = 256 * 1024,
                 compression: CompressionType = CompressionType.ZSTD) -> None:
        self._file: BinaryIO | None = None
        if isinstance(output, str | Path):
            self._file = Path(output).open("wb")  # noqa: SIM115 - closed in finish()
            output = self._file
        self._writer = Writer(output, chunk_size=chunk_size, compression=compression)
        self._writer.start(profile=PROFILE, library="lead-hil")
        self._json_schemas: dict[str, int] = {}
        self._pb_schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence: dict[int, int] = {}
        self._lock = threading.Lock()
        self.finished = False

    # --- channels -------------------------------------------------------------------------------------

    def _json_channel(self, topic: str, schema: Mapping[str, Any]) -> int:
        channel = self._channels.get(topic)
        if channel is None:
            title = str(schema.get("title", topic))
            sid = self._json_schemas.get(title)
            if sid is None:
                sid = self._writer.register_schema(title, "jsonschema", json.dumps(schema).encode())
                self._json_schemas[title] = sid
            channel = self._writer.register_channel(topic, "json", sid)
            self._channels[topic] = channel
        return channel

    def _pb_channel(self, topic: str, message: Message) -> int:
        channel = self._channels.get(topic)
        if channel is None:
            name = message.DESCRIPTOR.full_name
            sid = self._pb_schemas.get(name)
            if sid is None:
                sid = register_schema(self._writer, type(message))
                self._pb_schemas[name] = sid
            channel = self._writer.register_channel(topic, "protobuf", sid)
            self._channels[topic] = channel
        return channel

    def _write(self, channel: int, t: float, data: bytes, publish_t: float | None = None) -> None:
        seq = self._sequence.get(channel, 0)
        self._sequence[channel] = seq + 1
        self._writer.add_message(channel, ns(t), data, ns(t if publish_t is None else publish_t), seq)

    # --- records --------------------------------------------------------------------------------------

    def json(self, topic: str, t: float, record: Mapping[str, Any],
             schema: Mapping[str, Any] | None = None) -> None:
        """A JSON record (telemetry, truth, fault schedule, ...) on `topic` at harness time t."""
        data = json.dumps(record, separators=(",", ":"), allow_nan=True).encode()
        with self._lock:
            self._write(self._json_channel(topic, schema or {"title": topic, "type": "object"}), t, data)

    def serial(self, t: float, port: str, direction: str, data: bytes, *,
               written: float | None = None) -> None:
        """Bytes seen on a serial line; direction is device_to_host or host_to_device. `written`: when
        the rig handed a device's bytes to the port, if not at their time t (a reply queued behind the
        line's earlier bytes has a later t); a replay writes them then too."""
        if direction not in ("device_to_host", "host_to_device"):
            raise ValueError(f"direction must be device_to_host or host_to_device, not {direction!r}")
        record: dict[str, object] = {"port": port, "direction": direction,
                                     "data": base64.b64encode(data).decode()}
        if written is not None and written != t:
            record["written"] = written
        with self._lock:
            self._write(self._json_channel(f"/serial/{port}/{direction}", SERIAL_SCHEMA), t,
                        json.dumps(record, separators=(",", ":")).encode())

    def can(self, t: float, arbitration_id: int, data: bytes, *, channel: str = "can0",
            is_extended_id: bool = False, is_remote_frame: bool = False, is_error_frame: bool = False,
            dlc: int | None = None, wire_time: float = 0.0) -> None:
        """A CAN frame at its bus time t."""
        record = {"arbitration_id": arbitration_id, "is_extended_id": is_extended_id,
                  "is_remote_frame": is_remote_frame, "is_error_frame": is_error_frame,
                  "dlc": len(data) if dlc is None else dlc, "data": base64.b64encode(data).decode(),
                  "channel": channel, "wire_time": wire_time}
        with self._lock:
            self._write(self._json_channel(f"/can/{channel}", CAN_SCHEMA), t,
                        json.dumps(record, separators=(",", ":")).encode())

    def _pb(self, topic: str, t: float, message: Message) -> None:
        with self._lock:
            self._write(self._pb_channel(topic, message), t, message.SerializeToString())

    def depth(self, t: float, topic: str, frame_id: str, depth_mm: np.ndarray) -> None:
        """A depth image (uint16 millimetres) as foxglove.RawImage, encoding 16UC1."""
        img = np.ascontiguousarray(depth_mm, dtype="<u2")
        msg = RawImage(frame_id=frame_id, width=img.shape[1], height=img.shape[0], encoding="16UC1",
                       step=img.shape[1] * 2, data=img.tobytes())
        msg.timestamp.FromNanoseconds(ns(t))
        self._pb(topic, t, msg)

    def laser_scan(self, t: float, topic: str, frame_id: str, start_angle: float, end_angle: float,
                   ranges: np.ndarray, intensities: np.ndarray | None = None) -> None:
        """A planar scan as foxglove.LaserScan (ranges in metres; inf where nothing was hit)."""
        msg = LaserScan(frame_id=frame_id, start_angle=start_angle, end_angle=end_angle,
                        ranges=np.asarray(ranges, float).tolist(),
                        intensities=[] if intensities is None else np.asarray(intensities, float).tolist())
        msg.timestamp.FromNanoseconds(ns(t))
        msg.pose.orientation.w = 1.0
        self._pb(topic, t, msg)

    def transform(self, t: float, parent: str, child: str, xyz: Any, quat_xyzw: Any,
                  topic: str = "/tf") -> None:
        msg = FrameTransform(parent_frame_id=parent, child_frame_id=child)
        msg.timestamp.FromNanoseconds(ns(t))
        msg.translation.x, msg.translation.y, msg.translation.z = (float(v) for v in xyz)
        (msg.rotation.x, msg.rotation.y, msg.rotation.z, msg.rotation.w) = (float(v) for v in quat_xyzw)
        self._pb(topic, t, msg)

    def pose(self, t: float, topic: str, frame_id: str, xyz: Any, quat_xyzw: Any) -> None:
        msg = PoseInFrame(frame_id=frame_id)
        msg.timestamp.FromNanoseconds(ns(t))
        p, q = msg.pose.position, msg.pose.orientation
        p.x, p.y, p.z = (float(v) for v in xyz)
        q.x, q.y, q.z, q.w = (float(v) for v in quat_xyzw)
        self._pb(topic, t, msg)

    def metadata(self, name: str, data: Mapping[str, str]) -> None:
        with self._lock:
            self._writer.add_metadata(name, dict(data))

    def finish(self) -> None:
        """Write the summary and close; safe to call more than once."""
        with self._lock:
            if self.finished:
                return
            self.finished = True
            self._writer.finish()  # type: ignore[no-untyped-call]
            if self._file is not None:
                self._file.close()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.finish()


def recover(damaged: str | Path, output: str | Path) -> int:
    """Copy every whole record of a recording cut short (a run killed outright, before its summary was
    written) into a finished file that any MCAP reader opens, its metadata (the run's: scenario, seed,
    which devices were emulated) included; returns the number of messages saved."""
    from mcap.records import Channel, Message, Metadata, Schema

    from hil.recording.whole_records import whole_records

    saved = 0
    with Path(damaged).open("rb") as src, Path(output).open("wb") as dst:
        writer = Writer(dst)
        writer.start(profile=PROFILE, library="lead-hil recover")
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for record in whole_records(src):  # up to the cut: everything before it is saved
            if isinstance(record, Schema) and record.id not in schemas:
                schemas[record.id] = writer.register_schema(record.name, record.encoding, record.data)
            elif isinstance(record, Channel) and record.id not in channels:
                channels[record.id] = writer.register_channel(
                    record.topic, record.message_encoding, schemas.get(record.schema_id, 0),
                    dict(record.metadata))
            elif isinstance(record, Message) and record.channel_id in channels:
                writer.add_message(channels[record.channel_id], record.log_time, record.data,
                                   record.publish_time, record.sequence)
                saved += 1
            elif isinstance(record, Metadata):
                writer.add_metadata(record.name, dict(record.metadata))
        writer.finish()  # type: ignore[no-untyped-call]
    return saved
