"""One time base for every device: the encoder board's clock is the master (docs/core-app.md).

Each other device clock (MTi SampleTimeFine, the laser's ms timer, the Kinect's µs, the StarGazer's
result count) is mapped by a constant offset, fixed once at that device's first sample: the offset
makes that sample's time equal to the newest master time the core has received when it arrives. The
mapping is then a pure function of the device's own timestamps, so sample order and cycle membership
never depend on arrival times again. The error of the offset is the difference of the two transports'
latencies (a few ms on the robot; zero in a lockstep rig, whose clock stands still while the core starts).
Decision: clock rate differences (crystal ppm) are not estimated; 50 ppm is 3 ms a minute.
"""

from __future__ import annotations

import math

MASTER = "encoders"


class TimeBase:
    def __init__(self) -> None:
        self.master_newest = -math.inf
        self.offsets: dict[str, float] = {}
        self.unmapped: dict[str, int] = {}  # samples dropped because the master had not spoken yet

    def to_master(self, stream: str, t: float) -> float | None:
        """Master time of a sample stamped t by `stream`'s clock; None before the master's first sample."""
        if stream == MASTER:
            self.master_newest = max(self.master_newest, t)
            return t
        offset = self.offsets.get(stream)
        if offset is None:
            if self.master_newest == -math.inf:
                self.unmapped[stream] = self.unmapped.get(stream, 0) + 1
                return None
            offset = self.offsets[stream] = self.master_newest - t
        return t + offset
