"""The faults on one link's line, as the link applies them: what the host receives while they last.
A serial line's (serial.*), and the Kinect's USB link's (kinect.drop, kinect.unplug: whole frames)."""

from __future__ import annotations

import numpy as np

from hil.faults import serial_line
from hil.faults.runner import InForce

# what a fault does to one emission, with probability p: the name after the kind's family
RANDOM = {"noise": serial_line.noise, "loss": serial_line.loss, "drop": serial_line.drop,
          "corrupt": serial_line.corrupt}


class LineFaults(InForce):
    """Acts the faults on one device's line, by what they do (the kind's name after its family). Only the
    device-to-host direction is disturbed, except by an unplugged cable, which also swallows what the
    host sends (the device never sees it)."""

    def __init__(self, rng: np.random.Generator) -> None:
        super().__init__()
        self.rng = rng

    @property
    def unplugged(self) -> bool:
        return any(f.kind.endswith(".unplug") for f in self.active)

    def to_host(self, data: bytes) -> bytes:
        """One emission (a frame) as the host receives it."""
        for f in self.active:
            what = f.kind.partition(".")[2]
            if what == "unplug":
                return b""
            if what == "baud":
                data = serial_line.baud(data, float(f.params["ratio"]))
            else:
                data = RANDOM[what](data, float(f.params["p"]), self.rng)
        return data

    def to_device(self, data: bytes) -> bytes:
        return b"" if self.unplugged else data
