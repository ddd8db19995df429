"""Emulator + transport pairs, stepped by the rig: host bytes in, emissions out, everything recorded.

A pair never reads a clock: `poll(t)` takes what the host sent by rig time t, `step(t)` hands the
emulator that and returns its emissions (stamped with their own device time); the rig writes them in
time order across all devices (`write`), and the recorder gets each chunk at its device time. In real
time `on_time` hands the port writes to delivery workers (hil.delivery.process) that send each chunk at
the wall time of its device time; what is recorded, and when, does not change.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

from firmware_emulators.serial_device import Emission, SerialDevice
from hil.clock import RealtimeClock
from hil.delivery.process import DeliveryProcess, Outlet
from hil.faults.line import LineFaults
from hil.ports.port import Port
from hil.recording.writer import Records


@dataclass
class SerialLink:
    """One serial emulator on its port (pty, TCP or the Kinect's Unix socket)."""

    # the real-time delivery worker its writes go to, and whether that one runs under SCHED_FIFO
    WORKER: ClassVar[str] = "serial lines"
    WORKER_FIFO: ClassVar[bool] = True
    LINE_FAULTS: ClassVar[bool] = True  # a serial line that the serial.* faults can disturb

    name: str
    device: SerialDevice[Any]
    port: Port
    truth: Callable[[], Any]  # the device's truth now, from the world (held since the last physics step)
    recorder: Records
    where: str  # what the core opens: a pty path, socket://host:port, a socket path
    rx: bytes = b""
    bytes_out: int = 0
    send: Callable[[Emission], object] | None = None  # real time: to a delivery worker (default: at once)
    line: LineFaults | None = None  # the faults on its line (what the host receives instead)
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
            self.recorder.serial(t, self.name, "host_to_device", data)  # as the host sent it
            self.rx += data if self.line is None else self.line.to_device(data)

    def due(self, t: float) -> bool:
        nxt = self.next_at
        return bool(self.rx) or (nxt is not None and nxt <= t)

    def awaited(self) -> int | None:
        """A frame (its timestamp, us) the core must have taken before this link writes its next one:
        none here (the Kinect's link has one, hil.devices.kinect)."""
        return None

    def forget_awaited(self) -> None:
        """The frames written so far were taken before the core cycled: none is awaited any more."""

    def step(self, t: float) -> list[Emission]:
        if self.due(t):
            self.device.set_truth(self.truth())
        rx, self.rx = self.rx, b""
        return self.device.step(t, rx)

    def write(self, e: Emission, t: float | None = None) -> None:
        """Send an emission (at rig time t, if known: recorded with it when that is not its own time).
        Recorded is what the host receives: after the line's faults."""
        if self.line is not None and self.line.active:
            e = Emission(e.t, self.line.to_host(e.data))
            if not e.data:
                return
        self._send(e)
        self.recorder.serial(e.t, self.name, "device_to_host", e.data, written=t)

    def _send(self, e: Emission) -> None:
        if self.send is None:
            self.port.write(e.data)
        else:
            self.send(e)
        self.bytes_out += len(e.data)


def on_time(links: list[SerialLink], clock: RealtimeClock) -> list[DeliveryProcess]:
    """Real time: each link's writes go to the delivery worker its class names, which sends them at
    `clock.wall(e.t)` (the serial lines share one under SCHED_FIFO; the Kinect has its own)."""
    workers: dict[str, DeliveryProcess] = {}
    for link in links:
        if link.WORKER not in workers:
            workers[link.WORKER] = (DeliveryProcess(link.WORKER) if link.WORKER_FIFO
                                    else DeliveryProcess(link.WORKER, priority=None))
        worker = workers[link.WORKER]
        link.send = _sender(worker, clock, link.port.deliver_by(worker))
    return list(workers.values())


def _sender(worker: DeliveryProcess, clock: RealtimeClock, outlet: Outlet) -> Callable[[Emission], None]:
    def send(e: Emission) -> None:
        worker.submit(clock.wall(e.t), outlet, e.data)
    return send
