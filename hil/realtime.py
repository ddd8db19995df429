"""Real-time runners for benches, paced by the wall clock: a serial emulator on a byte transport, CAN
emulators on a python-can bus. The serial runner works as the rig does in real time: it steps the
device `lead` ahead of the wall clock and a delivery worker (hil.delivery.process) sends each emission
at its own device time."""

from __future__ import annotations

import select
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import can

from firmware_emulators.can_device import CanDevice, CanFrame
from firmware_emulators.serial_device import SerialDevice
from hil.delivery.process import DeliveryProcess
from hil.delivery.timing import LEAD
from hil.ports.port import Port

MAX_CATCH_UP = 1000  # missed device events replayed per wake-up, at most


def run_serial_realtime(
    device: SerialDevice[Any],
    transport: Port,
    truth: Callable[[float], Any],
    stop: threading.Event,
    *,
    max_wait: float = 0.002,
    lead: float = LEAD,
    clock: Callable[[], float] = time.monotonic,
) -> None:
    """Step `device` in wall time until `stop` is set: host bytes in, emissions out at their due time.

    `truth(t)` gives the scripted physical state at harness time t (seconds since start). The device is
    stepped `lead` ahead of `clock`, so a host's bytes are answered `lead` after they arrive (plus at most
    `max_wait`); emissions leave at time.monotonic() of their device time, written by a delivery worker.
    """
    t0 = clock()
    epoch = time.monotonic()  # device time 0 on the writer's clock (`clock` may be a test's)
    delivery = DeliveryProcess(f"{type(device).__name__} writer")
    try:
        outlet = transport.deliver_by(delivery)
        while not stop.is_set():
            now = clock() - t0
            due = device.next_event()
            wait = max_wait if due is None else min(max_wait, max(0.0, due - lead - now))
            ready, _, _ = select.select([transport.fileno()], [], [], wait)
            rx = transport.read() if ready else b""
            ahead = clock() - t0 + lead
            # When the runner was late (a loaded machine), step through the events it missed with the
            # truth of their own time, so a late sample is late on the wire but not wrong.
            for _ in range(MAX_CATCH_UP):
                due = device.next_event()
                if due is None or due >= ahead:
                    break
                device.set_truth(truth(due))
                for emission in device.step(due, b""):
                    delivery.submit(epoch + emission.t, outlet, emission.data)
            device.set_truth(truth(ahead))
            for emission in device.step(ahead, rx):
                delivery.submit(epoch + emission.t, outlet, emission.data)
    finally:
        delivery.close()


def run_can_realtime(
    devices: Sequence[CanDevice],
    bus: can.BusABC,
    stop: threading.Event,
    *,
    max_wait: float = 0.001,
    clock: Callable[[], float] = time.monotonic,
) -> None:
    """Step CAN `devices` in wall time on a python-can `bus` until `stop` is set.

    Received frames are stamped with this runner's clock (harness time since start): the bus's own
    timestamps come from another clock (the hub's, an adapter's). Error and remote frames are skipped.
    """
    t0 = clock()
    while not stop.is_set():
        now = clock() - t0
        due = min((d.next_event() or now + max_wait) for d in devices)
        msg = bus.recv(timeout=min(max_wait, max(0.0, due - now)))
        rx: list[CanFrame] = []
        while msg is not None:
            if not (msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id):
                rx.append(CanFrame(clock() - t0, msg.arbitration_id, bytes(msg.data)))
            msg = bus.recv(timeout=0.0)
        now = clock() - t0
        for device in devices:
            for frame in device.step(now, rx):
                bus.send(can.Message(arbitration_id=frame.can_id, data=frame.data, is_extended_id=False))
