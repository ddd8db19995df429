"""The contract between a serial device emulator and whatever carries its bytes (pty, TCP, replay)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, TypeVar

TruthT_contra = TypeVar("TruthT_contra", contravariant=True)


@dataclass(frozen=True)
class Emission:
    """Bytes the device starts sending at device time `t` (seconds on the harness clock)."""

    t: float
    data: bytes


class SerialDevice(Protocol[TruthT_contra]):
    """A stepped emulator of one device on one serial line.

    The harness owns the clock: it calls `set_truth` with what the physical device would sense now,
    then `step(t, rx)` with the bytes the host sent since the last step; the device returns what it
    transmits in (t_last, t], each chunk stamped with the time it would leave the device.
    """

    baudrate: int

    def set_truth(self, truth: TruthT_contra) -> None: ...

    def step(self, t: float, rx: bytes) -> list[Emission]: ...

    def next_event(self) -> float | None:
        """When the device next transmits unprompted (a sample clock), or None if it is idle."""
        ...
