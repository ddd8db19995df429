"""The contract between a CAN node emulator and whatever carries its frames (hub, python-can bus, replay)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True)
class CanFrame:
    """A classical CAN data frame (11-bit ID) at harness time `t` (s): received at, or sent at."""

    t: float
    can_id: int
    data: bytes


class CanDevice(Protocol):
    """A stepped emulator of one or more nodes on one CAN bus.

    The harness calls `step(t, rx)` with the frames the bus delivered since the last step (each stamped
    no later than t); the device returns the frames it sends in (t_last, t], stamped with their time.
    """

    def step(self, t: float, rx: list[CanFrame]) -> list[CanFrame]: ...

    def next_event(self) -> float | None:
        """When the device next acts unprompted (a timer, its control loop), or None if idle."""
        ...
