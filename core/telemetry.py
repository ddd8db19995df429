"""The core's telemetry, for a monitor on the robot (like the paper's monitoring program) or a rig.

Every message is one JSON object on a topic: "/core/cycle" once per control cycle, "/core/body" once
per depth frame (the tracker's user, as soon as the frame is taken), "/core/event" for what happens
once (device ready, stream lost, fault, stop). Two sinks, both optional:
- JSON lines over a Unix datagram socket that a monitor has bound (one datagram per message, topic in
  the object); nobody listening costs a counted, dropped datagram, never a stall;
- the core's own MCAP log (mcap library, JSON message encoding), stamped with the core's time (the
  master clock of core.timebase, ns): the writer never reads a clock. Chunks are small so a killed
  process loses little; `close()` finishes the file.
NaN and infinities become null (JSON has neither).
"""

from __future__ import annotations

import json
import math
import socket
from collections.abc import Mapping
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from mcap.writer import Writer

CYCLE, BODY, EVENT = "/core/cycle", "/core/body", "/core/event"
SCHEMA = json.dumps({"type": "object", "description": "lead-core telemetry, see docs/core-app.md"}).encode()


def plain(value: Any) -> Any:
    """JSON-safe copy: numpy to lists/floats, non-finite floats to None, tuples to lists."""
    if isinstance(value, float | np.floating):
        f = float(value)
        return f if math.isfinite(f) else None
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, np.integer):
        return int(value)
    return value


class Telemetry:
    def __init__(self, socket_path: str | None, mcap_path: str | None) -> None:
        self.socket_path = socket_path
        self.sent = 0
        self.dropped = 0  # datagrams nobody received (no monitor bound, or its buffer full)
        self._sock: socket.socket | None = None
        if socket_path is not None:
            self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
            self._sock.setblocking(False)
        self._file: BinaryIO | None = None
        self._writer: Writer | None = None
        self._channels: dict[str, int] = {}
        self._seq = 0
        if mcap_path is not None:
            Path(mcap_path).parent.mkdir(parents=True, exist_ok=True)
            self._file = open(mcap_path, "wb")  # noqa: SIM115  (closed in close())
            self._writer = Writer(self._file, chunk_size=32 * 1024)
            self._writer.start(profile="", library="lead-core")
            schema = self._writer.register_schema("lead_core.Telemetry", "jsonschema", SCHEMA)
            for topic in (CYCLE, BODY, EVENT):
                self._channels[topic] = self._writer.register_channel(topic, "json", schema)

    def publish(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        """`t`: core time (s) of the message."""
        body = json.dumps(plain({"topic": topic, "t": t, **message}), separators=(",", ":"),
                          allow_nan=False).encode()
        if self._sock is not None and self.socket_path is not None:
            try:
                self._sock.sendto(body, self.socket_path)
                self.sent += 1
            except OSError:  # no monitor bound (ENOENT, ECONNREFUSED) or its queue full (EAGAIN)
                self.dropped += 1
        if self._writer is not None:
            ns = max(0, round(t * 1e9)) if math.isfinite(t) else 0
            self._seq += 1
            self._writer.add_message(self._channels[topic], log_time=ns, data=body, publish_time=ns,
                                     sequence=self._seq)

    def close(self) -> None:
        if self._writer is not None and self._file is not None:
            self._writer.finish()  # type: ignore[no-untyped-call]
            self._file.close()
            self._writer = None
        if self._sock is not None:
            self._sock.close()
            self._sock = None
