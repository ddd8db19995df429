"""A recorded port played back as a device: each recorded device chunk at its recorded time, once the host
has sent as many bytes as it had before that chunk in the recording (a reply never comes before its
command). The replay rig (hil.replay) puts one on each serial port of the recording."""

from __future__ import annotations

from typing import Any

from firmware_emulators.serial_device import Emission
from hil.recording.reader import Chunk

NS = 1e-9  # a recording's times are whole nanoseconds: within this, a recorded time is the rig's


class ReplayDevice:
    """A SerialDevice that plays one port's recorded device chunks, each gated on the host's bytes."""

    def __init__(self, chunks: list[Chunk]) -> None:
        self._out: list[tuple[int, Chunk]] = []  # (host bytes before it, chunk)
        host = 0
        for c in chunks:
            if c.from_device:
                self._out.append((host, c))
            else:
                host += len(c.data)
        self.host = 0  # host bytes received so far
        self._i = 0
        self.mode: Any = None  # for KinectLink's checks: never renders
        self.baudrate = 0  # a recording has no line rate: its chunks keep their recorded times

    def set_truth(self, truth: Any) -> None:
        """The recording is the truth."""

    def next_event(self) -> float | None:
        if self._i < len(self._out) and self._out[self._i][0] <= self.host:
            return self._out[self._i][1].at
        return None

    def step(self, t: float, rx: bytes) -> list[Emission]:
        self.host += len(rx)
        out = []
        while (at := self.next_event()) is not None and at <= t + NS:
            c = self._out[self._i][1]
            out.append(Emission(c.t, c.data))  # written now, recorded at its own time
            self._i += 1
        return out

    @property
    def remaining(self) -> int:
        return len(self._out) - self._i
