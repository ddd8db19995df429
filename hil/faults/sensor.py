"""The faults that change what a sensor measures (a bias step, saturation, a stuck channel, a region with
no echo): while they last, the truth handed to the device's emulator is transformed, so the emulator's
own noise, quantisation and framing apply on top, as they would to the physical reading. Events that
act on the emulator itself (a reset) go to `on_event`."""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

from hil.faults.fault import Fault
from hil.faults.runner import InForce

T = TypeVar("T")


class SensorFaults(InForce, Generic[T]):
    def __init__(self, transform: Callable[[T, Fault], T],
                 on_event: Callable[[Fault], None] | None = None) -> None:
        """`transform(truth, fault)`: the truth as the sensor reads it under one lasting fault."""
        super().__init__()
        self.transform, self.on_event = transform, on_event

    def start(self, f: Fault) -> None:
        if f.duration > 0:
            super().start(f)
        elif self.on_event is not None:
            self.on_event(f)

    def wrap(self, truth: Callable[[], T]) -> Callable[[], T]:
        """The truth source the emulator's link reads, with the active faults applied in their order."""
        def faulty() -> T:
            value = truth()
            for f in self.active:
                value = self.transform(value, f)
            return value
        return faulty
