"""The lockstep rig's gate on the core (docs/rig.md, "The core in the loop"): the hub holds the core's
frames, and at each cycle boundary T_k + cycle_lag the rig waits until the core has answered cycle k
(`CycleWait`) and releases them onto the bus then; once the core cycles, a Kinect frame waits until the
core has taken the link's last one (its /core/body message). Both waits time out, counted.

A core that has not answered at a boundary and waits, idle with nothing unread, is waiting for its
inputs (a device fell silent: a fault): time runs on an event at a time, as in its start-up, until it
answers; its next boundaries then follow the cycles it runs (it skips those a lost stream held back)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

from hil.canbus.hub import CanHub
from hil.coreside.cycle_wait import CycleWait
from hil.coreside.telemetry_sink import TelemetrySink
from hil.devices.link import SerialLink
from hil.profile import Profile

PART = "core wait"  # the waits' name in the rig's profile


class CoreGate:
    def __init__(self, hub: CanHub, nodes: tuple[int, ...], period: float, lag: float, timeout: float,
                 telemetry: TelemetrySink | None, profile: Profile) -> None:
        self.hub, self.period, self.lag, self.timeout, self.telemetry = hub, period, lag, timeout, telemetry
        self.profile = profile
        self.cycles = CycleWait(nodes)
        hub.arrival_observers.append(self.cycles.arrived)
        hub.hold = True
        self.first_cycle = period  # T_1 = its boundary; with the core attached, from `cycling`
        self.next_cycle = 1  # the next control cycle the core must answer
        self.frames = False  # the frame gate: on once the core cycles
        self.frame_timeouts = 0
        self.idle: Callable[[bool], bool] | None = None  # the core waits, nothing unread (after a write?)
        self.waiting = False  # the core waits for its inputs: the rig runs an event, then asks again
        self.waited_events = 0  # events run while it waited
        self.skipped = 0  # boundaries passed with the cycles the core skipped

    def cycling(self, first_cycle: float, links: Sequence[SerialLink],
                idle: Callable[[bool], bool] | None = None) -> None:
        """The core's start-up is over: its cycles count from `first_cycle`, its frames are gated.
        `idle(written)`: the core has been seen waiting with nothing unread (hil.coreside.startup)."""
        self.first_cycle, self.idle = first_cycle, idle
        self.cycles.restart()
        self.frames = True
        for link in links:
            link.forget_awaited()  # start-up's frames were taken before `cycling` (hil.coreside.startup)

    def boundary(self, cycle: int | None = None) -> float:
        """When the rig waits for the answer to its `cycle`-th cycle (from 1; default the next): T_k + lag."""
        k = self.next_cycle if cycle is None else cycle
        return self.first_cycle + (k - 1 + self.skipped) * self.period + self.lag

    def end(self, until: float) -> float:
        """A run's end: the last cycle boundary by `until`. Nothing happens after the last cycle waited
        for, so a recording's length is its number of cycles, and its replay, run for as many, ends at the
        same event (from the core's telemetry it once waited for one more)."""
        last = math.floor((until - self.boundary(1)) / self.period + 1e-6) + 1
        return self.boundary(last) if last >= self.next_cycle else until

    def answer(self, now: float, written: bool) -> bool:
        """The core answers cycle k with its SYNC and RPDOs once its inputs are complete up to T_k, which
        they are, whatever the streams' phases, by T_k + cycle_lag; the hub held them (and whatever the
        core sent before them), and they go on the wire now, at that time. False: it has not, and waits
        (`waiting`): the rig runs the next event and asks again. `written`: the rig wrote since it last
        asked."""
        k = self.next_cycle
        with self.profile.part(PART):
            done = self.cycles.wait(k, 0.0, count=False)
            if not done and self.idle is not None and self.idle(written):
                done = self.cycles.end(k) is not None
                if not done:  # seen waiting, and still no answer: it waits for its inputs
                    self.waiting = True
                    self.waited_events += 1
                    return False
            if not done:
                self.cycles.wait(k, self.timeout)
        self.hub.release(self.cycles.end(k))
        self.next_cycle += 1
        while self.boundary() < now:  # it skipped the cycles a lost stream held back: so does the grid
            self.skipped += 1
        return True

    def before_write(self, link: SerialLink, t: float) -> None:
        """A frame written before the core has taken the link's last (OpenNI2 keeps only a stream's
        newest) would replace it in some runs and not in others. The core publishes each frame's body
        (/core/body) as it takes it."""
        if self.frames and link.due(t) and (awaited := link.awaited()) is not None:
            assert self.telemetry is not None
            with self.profile.part(PART):
                if not self.telemetry.wait_frame(awaited, self.timeout):
                    self.frame_timeouts += 1

    @property
    def answered(self) -> int:
        return self.next_cycle - 1

    def record(self) -> dict[str, Any]:
        return {"cycles": self.answered, "timeouts": list(self.cycles.timeouts),
                "frame_gate_timeouts": self.frame_timeouts, "waited_events": self.waited_events,
                "skipped_cycles": self.skipped,
                # the core's frames on the bus by the end: the start-up's and the cycles waited for (its
                # later ones, released as it stops, share the last boundary's bus time)
                "frames": self.hub.released}
