"""The faults on one serial line, as its link applies them: what the host receives while they last."""

from __future__ import annotations

import numpy as np

from hil.faults import serial_line
from hil.faults.fault import Fault


class LineFaults:
    """Acts the serial.* faults on one device's line. Only the device-to-host direction is disturbed,
    except by an unplugged cable, which also swallows what the host sends (the device never sees it)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.active: list[Fault] = []

    def start(self, f: Fault) -> None:
        self.active.append(f)

    def end(self, f: Fault) -> None:
        self.active.remove(f)

    @property
    def unplugged(self) -> bool:
        return any(f.kind == "serial.unplug" for f in self.active)

    def to_host(self, data: bytes) -> bytes:
        """One emission (a frame) as the host receives it."""
        for f in self.active:
            if f.kind == "serial.unplug":
                return b""
            if f.kind == "serial.noise":
                data = serial_line.noise(data, float(f.params["p"]), self.rng)
            elif f.kind == "serial.loss":
                data = serial_line.loss(data, float(f.params["p"]), self.rng)
            elif f.kind == "serial.baud":
                data = serial_line.baud(data, float(f.params["ratio"]))
            elif f.kind == "serial.drop":
                data = serial_line.drop(data, float(f.params["p"]), self.rng)
            elif f.kind == "serial.corrupt":
                data = serial_line.corrupt(data, float(f.params["p"]), self.rng)
        return data

    def to_device(self, data: bytes) -> bytes:
        return b"" if self.unplugged else data
