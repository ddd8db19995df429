"""The lockstep rig's start-up with the core attached: from the core's first byte to its `cycling` event.

While the core configures its devices, what each device answers (and when its streams start) depends on
the time at which each command reaches it, so time must not run while the core is busy. The rule:
- Time stands still while the core works: its bytes are answered at the time the rig stands at, and its
  CAN frames are released onto the bus then (the hub holds them).
- Time runs only while the core waits: every thread of its process asleep and none woken
  (hil.coreside.process_idle) for CONFIRM s, nothing the rig wrote left unread, nothing new from it; then time
  moves to the next thing: the end of a frame on the wire to a drive, else the next event; and the rule
  is applied again. A core that waits for a device's own time (a drive booting, the StarGazer's
  parameter update, the first encoder sample) gets it that way, an event at a time.
So the core's commands meet the same device times in every run, whatever the machine's load. The
start-up is recorded on /rig/startup (how often time stood still, how many events, how long it took).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from hil.canbus.hub import CanHub
from hil.clock import LockstepClock
from hil.coreside.process import CoreProcess
from hil.coreside.process_idle import Snapshot, snapshot
from hil.coreside.telemetry_sink import TelemetrySink
from hil.devices.link import SerialLink

CONFIRM = 0.001  # s the core must be seen waiting, with nothing new, before time runs (the hub's thread
# and the kernel's pty buffers pass on what it sent a moment later)
LANDING_MAX = 0.02  # s after a write within which its bytes are seen arriving (measured p99.9: 40 us)


class StartUpError(RuntimeError):
    """The core ended, or did not start cycling in time; the message says which and what it said."""


@dataclass
class StartUpReport:
    t: float = 0.0  # world time at the `cycling` event
    wall: float = 0.0  # s it took
    holds: int = 0  # times time stood still for the core
    events: int = 0  # events run while starting
    first_cycle: float = 0.0  # T_0, the core's first cycle (from `cycling`)
    landing_timeouts: int = 0  # writes whose arrival was not seen within LANDING_MAX (assumed landed)


class Stepper(Protocol):
    """How start-up runs the rig's time: the rig's own steps (hil.rig)."""

    def serial_step(self, t: float) -> int: ...
    def can_step(self, t: float) -> None: ...
    def next_event_time(self) -> float: ...
    def event(self, t: float) -> int: ...


@dataclass(frozen=True)
class CoreSide:
    """What start-up looks at and answers: the core's process and telemetry, the rig's ports and bus."""

    core: CoreProcess
    telemetry: TelemetrySink
    links: Sequence[SerialLink]
    hub: CanHub | None

    def unread(self) -> int:
        """Bytes the rig wrote to the core's ports that it has not read yet."""
        return sum(link.port.unread() for link in self.links)

    def wait_idle(self, timeout: float, written: bool = True) -> bool:
        """After a write (`written`: the rig's `stagger`), see its bytes arrive (unread, or the core woken;
        at most LANDING_MAX s), then wait until the core has taken everything written to it and all its
        threads have slept, none woken, for CONFIRM s; False (and nothing else) if `timeout` s passed
        first."""
        pid, hub = self.core.proc.pid, self.hub
        deadline = time.monotonic() + timeout
        last, since = snapshot(pid), time.monotonic()
        until = since + (LANDING_MAX if written else 0.0)
        while time.monotonic() < until:  # just written: first see it arrive, as StartUp does
            snap = snapshot(pid)
            if not snap.asleep or snap.sleeps != last.sleeps or self.unread() > 0:
                break
            time.sleep(0.0001)
        while (now := time.monotonic()) < deadline:
            snap = snapshot(pid)
            if (not snap.asleep or snap.sleeps != last.sleeps or self.unread()
                    or (hub is not None and hub.unread())):
                last, since = snap, now
            elif now - since >= CONFIRM:
                return True
            time.sleep(0.0002)
        return False


class StartUp:
    def __init__(self, rig: Stepper, side: CoreSide, clock: LockstepClock, timeout: float) -> None:
        self.rig, self.side, self.clock, self.timeout = rig, side, clock, timeout
        self.report = StartUpReport()
        self._last_activity = -1.0  # wall time of the core's last byte or frame (never: < 0)
        self._last_write = 0.0
        self._landed = True  # the last write's bytes have been seen arriving (see _drained)
        self._snap = Snapshot(False, 0, 0)  # the core process's state at the last look
        self._sleeps_at_write = 0

    # -- what the core does ----------------------------------------------------------------------------
    def _serve(self, t: float) -> bool:
        """Answer whatever the core sent, at time t; True if it had sent something."""
        rig, hub = self.rig, self.side.hub
        active = False
        for link in self.side.links:
            before = len(link.rx)
            link.poll(t)
            active |= len(link.rx) > before
        if active:
            self._written(rig.serial_step(t))
        if hub is not None and hub.release():
            active = True
            rig.can_step(t)
        if hub is not None and hub.last_arrival > self._last_activity:
            active = True
        if active:
            self._last_activity = time.monotonic()
        return active

    def _written(self, n: int) -> None:
        if n:
            self._last_write = time.monotonic()
            self._landed = False
            self._sleeps_at_write = self._snap.sleeps  # taken before the write

    def _drained(self, snap: Snapshot) -> bool:
        """Nothing the rig wrote is left for the core to read. A pty hands written bytes on a moment
        later (a kernel worker): until they have been seen unread, or the core seen awake (or woken
        since: its sleep count), after the last write, "nothing unread" may mean "not there yet";
        LANDING_MAX bounds that wait (counted)."""
        left = self.side.unread()
        if not self._landed:
            if left or not snap.asleep or snap.sleeps != self._sleeps_at_write:
                self._landed = True
            elif time.monotonic() - self._last_write > LANDING_MAX:
                self._landed = True
                self.report.landing_timeouts += 1
            else:
                return False
        return left == 0 and (self.side.hub is None or self.side.hub.unread() == 0)

    # -- the loop --------------------------------------------------------------------------------------
    def run(self) -> StartUpReport:
        rig, clock = self.rig, self.clock
        core, telemetry, hub = self.side.core, self.side.telemetry, self.side.hub
        wall0 = time.monotonic()
        deadline = wall0 + self.timeout
        held = False
        waiting_since: float | None = None  # wall time since which the core has been seen waiting
        while (cycling := telemetry.cycling()) is None:
            telemetry.poll()
            if not core.running():
                raise StartUpError(f"the core ended during its start-up (exit status "
                                   f"{core.proc.returncode}):\n{core.tail()}")
            now = time.monotonic()
            if now > deadline:
                raise StartUpError(f"the core did not start cycling within {self.timeout} s; it said:\n"
                                   f"{core.tail()}")
            t = clock.now()
            before, self._snap = self._snap, snapshot(core.proc.pid)
            if self._snap.sleeps != before.sleeps:
                waiting_since = None  # it did something since the last look
            if self._serve(t):
                held, waiting_since = True, None
                continue
            started = self._last_activity >= 0
            if not started or not self._drained(self._snap) or not self._snap.asleep:
                waiting_since = None
                time.sleep(0.0002)
                continue
            if waiting_since is None or now - waiting_since < CONFIRM:
                waiting_since = now if waiting_since is None else waiting_since
                time.sleep(0.0002)
                continue
            if held:
                self.report.holds += 1
                held = False
            wire = hub.next_local_delivery(t) if hub is not None else None
            if wire is not None:  # frames on the wire to the drives arrive at their end
                self._step(wire, can_only=True)
            else:
                self._step(rig.next_event_time(), can_only=False)
            waiting_since = None
        self.report.t = clock.now()
        self.report.wall = time.monotonic() - wall0
        self.report.first_cycle = float(cycling["first"])
        return self.report

    def _step(self, t: float, *, can_only: bool) -> None:
        rig = self.rig
        self.clock.advance(t)
        self.report.events += 1
        if can_only:
            rig.can_step(t)
            return
        self._written(rig.event(t))

    def record(self) -> dict[str, Any]:
        r = self.report
        return {"t": r.t, "wall_s": r.wall, "holds": r.holds, "events": r.events,
                "first_cycle": r.first_cycle, "landing_timeouts": r.landing_timeouts, "confirm_s": CONFIRM}

