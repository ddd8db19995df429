"""Emulator + transport pairs, stepped by the rig: host bytes in, emissions out, everything recorded.

A pair never reads a clock: `poll(t)` takes what the host sent by rig time t, `step(t)` hands the
emulator that and returns its emissions (stamped with their own device time); the rig writes them in
time order across all devices (`write`), and the recorder gets each chunk at its device time. In real
time `on_time` hands the port writes to delivery workers (hil.delivery_process) that send each chunk at
the wall time of its device time; what is recorded, and when, does not change.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from core.protocols import scip2
from firmware_emulators.can_device import CanFrame
from firmware_emulators.cia402 import Cia402Drive
from firmware_emulators.kinect import KinectEmulator
from firmware_emulators.kinect_wire import decode_frame
from firmware_emulators.serial_device import Emission, SerialDevice
from firmware_emulators.utm30lx import Utm30lx
from hil.canhub import LocalNode
from hil.clock import RealtimeClock
from hil.delivery_process import DeliveryProcess, Outlet
from hil.recorder import Records
from hil.truth_adapters import drive_loads, kinect


class Transport(Protocol):
    def read(self, limit: int = 65536) -> bytes: ...
    def write(self, data: bytes) -> int: ...
    def deliver_by(self, worker: DeliveryProcess) -> Outlet: ...
    def close(self) -> None: ...


@dataclass
class SerialLink:
    """One serial emulator on its port (pty, TCP or the Kinect's Unix socket)."""

    name: str
    device: SerialDevice[Any]
    port: Transport
    truth: Callable[[], Any]  # the device's truth now, from the world (held since the last physics step)
    recorder: Records
    where: str  # what the core opens: a pty path, socket://host:port, a socket path
    rx: bytes = b""
    bytes_out: int = 0
    send: Callable[[Emission], object] | None = None  # real time: to a delivery worker (default: at once)
    # the device's next event as of its last step: only a step or host bytes change it, and the rig's
    # loop asks for it at every event of every device
    next_at: float | None = field(default=None, init=False)
    part: str = field(default="", init=False)  # its name in the rig's profile

    def __post_init__(self) -> None:
        self.part = f"emulator {self.name}"
        self.refresh()

    def refresh(self) -> None:
        """Read the device's next event again: the rig calls it after each `step`."""
        self.next_at = self.device.next_event()

    def poll(self, t: float) -> None:
        data = self.port.read()
        if data:
            self.recorder.serial(t, self.name, "host_to_device", data)
            self.rx += data

    def due(self, t: float) -> bool:
        nxt = self.next_at
        return bool(self.rx) or (nxt is not None and nxt <= t)

    def step(self, t: float) -> list[Emission]:
        if self.due(t):
            self.device.set_truth(self.truth())
        rx, self.rx = self.rx, b""
        return self.device.step(t, rx)

    def write(self, e: Emission, t: float | None = None) -> None:
        """Send an emission (at rig time t, if known: recorded with it when that is not its own time)."""
        self._send(e)
        self.recorder.serial(e.t, self.name, "device_to_host", e.data, written=t)

    def _send(self, e: Emission) -> None:
        if self.send is None:
            self.port.write(e.data)
        else:
            self.send(e)
        self.bytes_out += len(e.data)


@dataclass
class KinectLink(SerialLink):
    """The Kinect: truth rendered only for a frame that is due, at the size the driver asked for; frames
    are recorded as depth images (foxglove.RawImage, mm), not as bytes."""

    device: KinectEmulator  # type: ignore[assignment]  # a SerialDevice but for its baud rate (USB)
    render: Callable[[int, int], Any] = field(default=lambda w, h: None)
    last_frame_us: int | None = None  # the timestamp of the last frame written

    def step(self, t: float) -> list[Emission]:
        emu = self.device
        rx, self.rx = self.rx, b""
        nxt = self.next_at
        if emu.mode is not None and nxt is not None and nxt <= t:
            emu.set_truth(kinect(self.render(emu.mode.width, emu.mode.height)))
        return emu.step(t, rx)  # a new mode's first frame is due a tick later

    def write(self, e: Emission, t: float | None = None) -> None:
        self._send(e)
        frame = decode_frame(e.data)
        self.last_frame_us = frame.timestamp_us
        self.recorder.depth(e.t, "/kinect/depth", "kinect", np.asarray(frame.depth_mm))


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
                self.recorder.laser(e.t, "/laser/scan", "laser", (m.start - spec.afrt) * step,
                                    (m.start + (len(mm) - 1) * m.group - spec.afrt) * step, ranges)


@dataclass
class DriveNode:
    """One CiA 402 drive on the hub (an in-process node: the rig decides every frame's bus time)."""

    drive: Cia402Drive
    node: LocalNode

    def step(self, t: float, wheel_speed: float, load: float) -> None:
        """Frames delivered by t in, the world's wheel state in, its frames out onto the bus.

        The world is the physics: the motor model's speed is set to the wheel's (times the gear ratio)
        before each step, so drive and world never drift apart; the world's load acts between steps."""
        rx = [CanFrame(f.end, f.can_id, f.data) for f in self.node.receive(t) if not f.error]
        self.drive.set_truth(load)
        self.drive.motor.omega = wheel_speed * self.drive.params.gear_ratio
        for f in self.drive.step(t, rx):
            self.node.send(f.t, f.can_id, f.data)

    def wheel_torque(self) -> float:
        return self.drive.truth().torque


def on_time(links: list[SerialLink], clock: RealtimeClock) -> list[DeliveryProcess]:
    """Real time: each link's writes go to a delivery worker that sends them at `clock.wall(e.t)`. The
    Kinect has its own: a depth frame (150-600 KB) takes a worker a while to take in and send on, which
    no serial line should wait for; not under SCHED_FIFO, which would keep the kernel's pty work off
    its CPU meanwhile (docs/rig.md), and a frame carries its own timestamp."""
    workers: dict[bool, DeliveryProcess] = {}
    for link in links:
        kinect = isinstance(link, KinectLink)
        if kinect not in workers:
            workers[kinect] = (DeliveryProcess("kinect", priority=None) if kinect
                               else DeliveryProcess("serial lines"))
        link.send = _sender(workers[kinect], clock, link.port.deliver_by(workers[kinect]))
    return list(workers.values())


def _sender(worker: DeliveryProcess, clock: RealtimeClock, outlet: Outlet) -> Callable[[Emission], None]:
    def send(e: Emission) -> None:
        worker.submit(clock.wall(e.t), outlet, e.data)
    return send


def drive_inputs(wheels: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    """(speed, load) for the left and the right drive, each in its own motor's sign."""
    left_load, right_load = drive_loads(wheels)
    return (wheels.left.speed, left_load), (-wheels.right.speed, right_load)


__all__ = ["DriveNode", "KinectLink", "LaserLink", "SerialLink", "drive_inputs", "on_time"]
