"""A scripted CANopen master for runs without the core: drives the two emulated CiA 402 drives over
the hub the way a master does (NMT start, mode CSV by SDO, the power state machine by RPDO1's
controlword, then a target velocity in RPDO1 and one SYNC every control cycle). Only raw frames from
core.protocols.canopen: it checks no answers, so it stands in for the core's commands, not its client.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable

from core.protocols import canopen as co
from hil.canbus.hub import LocalNode

CSV = 9
START_AT = 0.1  # s: after the drives' 50 ms boot-up
ENABLE = (0x06, 0x07, 0x0F)  # shutdown, switch on, enable operation: one per cycle
Command = Callable[[float], tuple[float, float]]  # t -> (v m/s, omega rad/s)


class ScriptedMaster:
    def __init__(self, node: LocalNode, command: Command, *, period: float, nodes: tuple[int, int],
                 wheel_radius: float, track_width: float, gear_ratio: float, counts: int) -> None:
        self.node, self.command, self.period, self.nodes = node, command, period, nodes
        self.r, self.half = wheel_radius, track_width / 2
        self.counts_per_rad = gear_ratio * counts / (2 * math.pi)  # motor increments per wheel radian
        self.cycle = 0
        self._configured = False

    def next_cycle(self) -> float:
        return START_AT + self.cycle * self.period

    def step(self, t: float) -> None:
        """Send what is due by t, each frame at its own bus time."""
        while self.next_cycle() <= t:
            tc = self.next_cycle()
            if not self._configured:
                self.node.send(tc, *co.nmt(co.NmtCommand.START, 0))
                for n in self.nodes:
                    self.node.send(tc, co.SDO_RX_BASE + n, co.sdo_download_request(0x6060, 0, bytes([CSV])))
                self._configured = True
            k = self.cycle - 1
            if k >= 0:
                cw = ENABLE[k] if k < len(ENABLE) else 0x0F
                v, w = self.command(tc) if k >= len(ENABLE) else (0.0, 0.0)
                left = (v - w * self.half) / self.r
                right = -(v + w * self.half) / self.r  # mirrored motor
                for n, speed in zip(self.nodes, (left, right), strict=True):
                    data = struct.pack("<Hi", cw, round(speed * self.counts_per_rad))
                    self.node.send(tc, co.RPDO_BASE[0] + n, data)
                self.node.send(tc, co.SYNC_ID, b"")
            self.cycle += 1
