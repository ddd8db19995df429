"""The real-time runner, when it wakes late, steps each missed device event with the truth of its time."""

from __future__ import annotations

import threading

from firmware_emulators.serial_device import Emission
from hil.ports.pty import PtyPort
from hil.realtime import run_serial_realtime


class Sampler:
    """Sends the truth it holds at each 10 ms tick of its own clock."""

    baudrate = 115200

    def __init__(self) -> None:
        self.n = 1
        self.truth = 0.0
        self.sent: list[tuple[float, float]] = []

    def set_truth(self, truth: float) -> None:
        self.truth = truth

    def next_event(self) -> float:
        return self.n * 0.01

    def step(self, t: float, rx: bytes) -> list[Emission]:
        out = []
        while self.n * 0.01 <= t:
            self.sent.append((self.n * 0.01, self.truth))
            out.append(Emission(self.n * 0.01, b"x"))
            self.n += 1
        return out


def test_a_late_wake_up_replays_missed_ticks_with_their_own_truth() -> None:
    stop = threading.Event()
    readings = iter([0.0, 0.0, 0.0, 0.2, 0.2, 0.2, 0.2])  # the runner oversleeps from 0 to 0.2 s

    def clock() -> float:
        try:
            return next(readings)
        except StopIteration:
            stop.set()
            return 0.2

    device = Sampler()
    with PtyPort() as port:
        run_serial_realtime(device, port, lambda t: t, stop, clock=clock, lead=0.005)  # stepped to 0.205 s
    assert [round(t, 2) for t, _ in device.sent] == [round(0.01 * i, 2) for i in range(1, 21)]
    assert all(truth == t for t, truth in device.sent)  # truth(t) = t, not the wake-up time
