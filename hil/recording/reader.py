"""A run's recording read back for replay and comparison: each serial port's chunks in the order they
were written (host and device interleaved, as they happened), the Kinect's frames, the CAN frames with
their bus and wire times, and the core's telemetry.

A file that is not a finished recording is refused with a `RecordingError` that says what it is: not an
MCAP file at all, or one cut short (a run killed before it wrote its summary: `lead-hil recover` saves
what it has), rather than the MCAP reader's own errors, which name a record length or a magic number."""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.writer import MCAP0_MAGIC
from numpy.typing import NDArray

from core.protocols import canopen as co


@dataclass(frozen=True)
class Chunk:
    t: float
    from_device: bool
    data: bytes
    written: float | None = None  # when the rig wrote a device's chunk, if not at t

    @property
    def at(self) -> float:
        """When it went on the line."""
        return self.t if self.written is None else self.written


@dataclass(frozen=True)
class Frame:
    end: float  # bus time: end of frame
    wire_time: float
    can_id: int
    data: bytes

    @property
    def from_node(self) -> bool:
        """Sent by a drive (TPDOs, SDO replies, EMCY, heartbeat/boot-up), not by the master."""
        function, node = self.can_id & 0x780, self.can_id & 0x7F
        return node != 0 and (function in (0x080, 0x580, 0x700) or self.can_id in _TPDO_IDS)


_TPDO_IDS = {base + n for base in co.TPDO_BASE for n in range(1, 128)}


@dataclass
class Recording:
    path: Path
    serial: dict[str, list[Chunk]] = field(default_factory=dict)
    depth: list[tuple[float, NDArray[np.uint16]]] = field(default_factory=list)
    can: list[Frame] = field(default_factory=list)
    cycles: list[dict[str, Any]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    core_wait: dict[str, Any] | None = None  # /rig/core_wait: the cycles the lockstep rig waited for

    @property
    def cycling(self) -> dict[str, Any] | None:
        """The core's `cycling` event: its first cycle's time T_0 (`first`) and its `period`."""
        return next((e for e in self.events if e.get("event") == "cycling"), None)

    def answered_until(self, lag: float) -> float:
        """Bus time up to which every frame of the core's belongs to a cycle the rig waited for (later
        ones were let go when the run ended); inf if that is not recorded."""
        cycling = self.cycling
        if self.core_wait is None or cycling is None:
            return float("inf")
        cycles = self.core_wait["cycles"] + self.core_wait.get("skipped_cycles", 0)  # waited for, skipped
        last = cycling["first"] + (cycles - 1) * cycling["period"]
        return float(last + lag + 0.002)  # its frames' wire times

    def emulated(self) -> set[str] | None:
        """The devices the recorded rig emulated, whose device side the recording holds (None: a
        recording from before the rig said so)."""
        names = self.metadata.get("run", {}).get("emulated")
        return None if names is None else set(names.split())

    def master_frames(self) -> list[Frame]:
        """What the core (the bus master) put on the bus."""
        return [f for f in self.can if not f.from_node]


class RecordingError(ValueError):
    """The file cannot be read back as a finished recording; the message says why and what to do."""


class CutShort(RecordingError):
    """An MCAP file without its end: what `lead-hil recover` is for."""


def check(path: str | Path) -> None:
    """Raise RecordingError unless `path` starts and ends as a finished MCAP file does."""
    with open(path, "rb") as f:
        head = f.read(len(MCAP0_MAGIC))
        size = f.seek(0, 2)
        f.seek(max(0, size - len(MCAP0_MAGIC)))
        tail = f.read()
    if head != MCAP0_MAGIC:
        raise RecordingError("not an MCAP recording (it does not begin with MCAP's magic bytes)")
    if size < 2 * len(MCAP0_MAGIC) or tail != MCAP0_MAGIC:
        raise CutShort(f"cut short: the run was killed before it finished the file; "
                             f"`lead-hil recover {path}` copies every whole record into a finished one")


def read(path: str | Path) -> Recording:
    check(path)
    try:
        return _read(path)
    except (McapError, EOFError) as exc:
        raise RecordingError(f"damaged ({type(exc).__name__}: {exc}); `lead-hil recover {path}` may save "
                             "its whole records") from exc


def _read(path: str | Path) -> Recording:
    rec = Recording(Path(path))
    with open(path, "rb") as f:
        reader = make_reader(f)
        for record in reader.iter_metadata():
            rec.metadata[record.name] = dict(record.metadata)
        for _, channel, message in reader.iter_messages(log_time_order=False):  # as written
            topic, t = channel.topic, message.log_time / 1e9
            if topic.startswith("/serial/"):
                d = json.loads(message.data)
                chunk = Chunk(t, d["direction"] == "device_to_host", base64.b64decode(d["data"]),
                              d.get("written"))
                rec.serial.setdefault(d["port"], []).append(chunk)
            elif topic == "/kinect/depth":
                img = RawImage()
                img.ParseFromString(message.data)
                depth = np.frombuffer(img.data, dtype="<u2").reshape(img.height, img.width)
                rec.depth.append((t, depth))
            elif topic.startswith("/can/"):
                d = json.loads(message.data)
                if not d["is_error_frame"]:
                    rec.can.append(Frame(t, float(d["wire_time"]), int(d["arbitration_id"]),
                                         base64.b64decode(d["data"])))
            elif topic == "/core/cycle":
                rec.cycles.append(json.loads(message.data))
            elif topic == "/core/event":
                rec.events.append(json.loads(message.data))
            elif topic == "/rig/core_wait":
                rec.core_wait = json.loads(message.data)
    rec.can.sort(key=lambda fr: fr.end)
    return rec
