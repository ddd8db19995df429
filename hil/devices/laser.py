"""The Hokuyo UTM-30LX: SCIP 2.0 on USB (a pty) or Ethernet (TCP on 127.0.0.1) (docs/robot-sensors.md).
Its scans are also recorded as foxglove.LaserScan: what the host gets, and the world's true ranges."""

from __future__ import annotations

import math
import socket
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from core.config import Section
from core.protocols import scip2
from firmware_emulators.serial_device import Emission
from firmware_emulators.utm30lx import Utm30lx
from hil.arguments import PORTS
from hil.devices.base import Build, Device, DeviceSpec
from hil.devices.link import SerialLink
from hil.faults.fault import Fault
from hil.faults.kind import FaultKind, Param
from hil.faults.sensor import SensorFaults
from hil.ports.tcp import TcpPort
from hil.stream_hosts import SocketHost, write_to_pty
from hil.truth_cache import TruthCache
from pybullet_world import truth

NAME = "laser"
FOV = (-3 * math.pi / 4, 3 * math.pi / 4)  # the world's 1081 rays
MD = b"MD0000108001000\n"  # steps 0..1080, no grouping, every scan, until QT


def scan_truth(t: truth.LaserTruth) -> np.ndarray:
    """The UTM-30LX's 1081 steps are the world's 1081 rays (-135..+135 deg at 0.25 deg)."""
    return np.asarray(t.ranges, dtype=np.float64)


def true_scan(cache: TruthCache) -> np.ndarray:
    """The world's scan now (cast once per physics step), recorded on /truth/laser."""
    def scan() -> np.ndarray:
        t = cache.world.laser()
        cache.recorder.laser_scan(t.t, "/truth/laser", NAME, *FOV, t.ranges)
        return scan_truth(t)
    return cache.get(NAME, scan, NAME)  # type: ignore[no-any-return]


@dataclass
class LaserLink(SerialLink):
    """The laser: its bytes, and each scan it sends also as a foxglove.LaserScan on /laser/scan (what
    the host gets, decoded by the shared SCIP 2.0 codec). Decision: error values (no echo, too near:
    below DMIN) are recorded as inf."""

    device: Utm30lx  # with the spec its scans need
    decoder: scip2.ReplyDecoder = field(default_factory=scip2.ReplyDecoder)

    def write(self, e: Emission, t: float | None = None) -> None:
        super().write(e, t)
        spec = self.device.spec
        for scan in self.decoder.feed(e.data):
            if isinstance(scan, scip2.Scan):
                m = scan.measure
                step = 2 * math.pi / spec.ares
                mm = scan.values.astype(np.float64)
                ranges = np.where(mm < spec.dmin, np.inf, mm / 1000.0)
                self.recorder.laser_scan(e.t, "/laser/scan", NAME, (m.start - spec.afrt) * step,
                                         (m.start + (len(mm) - 1) * m.group - spec.afrt) * step, ranges)


STEP = (FOV[1] - FOV[0]) / 1080  # rad between the 1081 rays


def no_echo(ranges: np.ndarray, f: Fault) -> np.ndarray:
    """No echo between two bearings (deg, the laser's frame): glass, a black surface, sunlight."""
    lo, hi = sorted((math.radians(float(f.params["from_deg"])), math.radians(float(f.params["to_deg"]))))
    bearing = FOV[0] + STEP * np.arange(ranges.size)
    return np.where((bearing >= lo) & (bearing <= hi), np.inf, ranges)


class Laser(Device):
    name = NAME
    stream = NAME
    seed_offset = 2
    core_model = "utm-30lx"
    fault_kinds = (FaultKind("laser.noecho", "no echo between two bearings (deg): glass, a black surface",
                             (NAME,), (Param("from_deg", -20.0, -135.0, 135.0),
                                       Param("to_deg", 20.0, -135.0, 135.0)), needs_duration=True),)

    def options(self, sec: Section) -> dict[str, Any]:
        return {"transport": sec.text("transport", "usb", choices=("usb", "ethernet")),
                "tcp_port": sec.integer("tcp_port", 0, min=PORTS[0], max=PORTS[1])}

    def build(self, b: Build, spec: DeviceSpec) -> None:
        device = Utm30lx(seed=b.seed + self.seed_offset)
        tr = b.truth
        faults = b.actors[NAME, NAME] = SensorFaults(no_echo)
        scan = faults.wrap(lambda: true_scan(tr))
        if spec.options["transport"] == "ethernet":
            tcp = TcpPort("127.0.0.1", int(spec.options["tcp_port"]))
            b.add(LaserLink(NAME, device, tcp, scan, b.recorder, "socket://{}:{}".format(*tcp.address)))
        else:
            b.serial(NAME, device, scan, LaserLink)

    def warm_up(self, world: Any) -> None:
        world.laser()

    def start_stream(self, where: str, mode: Any = None) -> SocketHost | None:
        if where.startswith("socket://"):
            host, port = where.removeprefix("socket://").rsplit(":", 1)
            return SocketHost(socket.create_connection((host, int(port))), MD)
        write_to_pty(where, MD)
        return None


DEVICE = Laser()
