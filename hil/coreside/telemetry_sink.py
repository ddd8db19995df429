"""The rig's end of the core's telemetry socket (core/telemetry.py: one JSON datagram per message).

The rig binds the Unix datagram socket that the core's `[telemetry] socket` names, as a monitor on the
robot would, takes what has arrived without blocking, and records each message on its topic at the
core's own time (the message's `t`), so the recording of two identical runs is identical.
"""

from __future__ import annotations

import contextlib
import json
import select
import socket
import time
from pathlib import Path
from typing import Any

from hil.recording.writer import Records


class TelemetrySink:
    def __init__(self, path: Path, recorder: Records) -> None:
        self.path = path
        self.recorder = recorder
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self._sock.bind(str(path))
        self._sock.setblocking(False)
        self.received = 0
        self.malformed = 0
        self.events: list[dict[str, Any]] = []  # /core/event messages, in order
        self.cycles = 0
        self.last_cycle: dict[str, Any] | None = None
        self.first_cycle: dict[str, Any] | None = None  # the core's cycle k = 0
        self.newest_frame_us = -1  # the Kinect timestamp of the newest depth frame the core has taken

    def poll(self) -> list[dict[str, Any]]:
        """Every message that has arrived, recorded; events are also kept in `events`."""
        out: list[dict[str, Any]] = []
        while True:
            try:
                data = self._sock.recv(1 << 20)
            except BlockingIOError:
                return out
            try:
                msg = json.loads(data)
                topic, t = str(msg["topic"]), float(msg["t"])
            except (ValueError, KeyError, TypeError):
                self.malformed += 1
                continue
            self.received += 1
            self.recorder.json(topic, t, msg)
            if topic == "/core/event":
                self.events.append(msg)
            elif topic == "/core/cycle":
                self.cycles += 1
                self.last_cycle = msg
                if msg.get("k") == 0:
                    self.first_cycle = msg
            elif topic == "/core/body" and isinstance(frame_us := msg.get("frame_us"), int):
                self.newest_frame_us = max(self.newest_frame_us, frame_us)
            out.append(msg)

    def wait_frame(self, frame_us: int, timeout: float) -> bool:
        """Wait (blocking on the socket, no polling) until the core has published its body for the depth
        frame stamped `frame_us` or a later one; False if `timeout` s passed first."""
        deadline = time.monotonic() + timeout
        while True:
            self.poll()
            if self.newest_frame_us >= frame_us:
                return True
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            select.select([self._sock], [], [], left)

    def event(self, name: str) -> dict[str, Any] | None:
        """The first event called `name`, if it has come."""
        return next((e for e in self.events if e.get("event") == name), None)

    def cycling(self) -> dict[str, Any] | None:
        """The core's `cycling` event (T_0 as `first`). The datagram queue (net.unix.max_dgram_qlen, 10)
        can lose it in a burst; the core's first cycle (k = 0, run at T_0) stands in for it then."""
        if (e := self.event("cycling")) is not None:
            return e
        if self.first_cycle is not None:
            return {"event": "cycling", "first": float(self.first_cycle["t"]), "from": "/core/cycle k=0"}
        return None

    def fileno(self) -> int:
        """The socket, to wait on for datagrams (select/poll)."""
        return self._sock.fileno()

    def close(self) -> None:
        self._sock.close()
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()
