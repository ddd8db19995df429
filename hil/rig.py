"""The rig: the world, every emulated device on its transport, the CAN hub with the two drives, the
recorder, and the one clock that steps them all (docs/rig.md).

The loop handles events in time order: physics steps (1/240 s), each serial device's own next emission
(so the MTi's samples leave at their 10 ms ticks, not at the next physics step), and the control-cycle
boundaries where a lockstep rig with a core attached waits for the core's answer. Truth is held from
the last physics step. The same loop runs in lockstep (never waits) and in real time (waits for the
wall clock before each event).
"""

from __future__ import annotations

import contextlib
import gc
import json
import math
import select
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from core import description
from core.config import ConfigError
from core.description import RobotDescription
from hil.canbus.hub import CanHub, bus_config
from hil.canbus.listener import BusListener
from hil.canbus.scripted_master import Command
from hil.clock import LockstepClock, RealtimeClock
from hil.coreside.gate import CoreGate
from hil.coreside.process import CoreProcess
from hil.coreside.startup import CoreSide, StartUp, StartUpError
from hil.coreside.telemetry_sink import TelemetrySink
from hil.delivery.fair_slice import LONG_SLICE, get_slice, kernel_default, set_slice
from hil.delivery.process import DeliveryProcess
from hil.devices.base import Build, Bus
from hil.devices.link import SerialLink, on_time
from hil.faults.fault import Fault
from hil.faults.runner import Actor, FaultRunner
from hil.faults.schedule import Schedule
from hil.profile import Profile
from hil.recording.process import RecorderProcess
from hil.rigfile import RigSpec
from hil.run_watch import RunWatch
from hil.truth_cache import TruthCache
from hil.verdict import Evaluation
from hil.world_stage import Stage, WorldStage
from pybullet_world.policy import UserPolicy

START_HOLD = 0.2  # s a button press lasts
TELEMETRY_POLL = 0.001  # s of wall time between looks at the core's telemetry socket (see run)
PORT_POLL = 0.001  # s of wall time between reads of the ports while cycling (see serial_step)


@dataclass
class Scenario:
    """What a run does: where the user goes and, until the core drives, the drives' scripted command."""

    name: str
    policy: Callable[[RigSpec], UserPolicy]
    drive_command: Command
    start_press: float | None = None  # s after the run's origin at which the user presses start (0.2 s)
    # the core's [navigation] (its configuration file says the mode, never the harness at run time)
    mode: str = "lead"  # "lead" (the user steers, test 3) | "waypoints" (autonomous, test 2)
    waypoints: tuple[tuple[float, float], ...] = ()  # world m, in order (waypoints mode)
    laps: int = 1
    duration: float | None = None  # s of world time when the command line does not say (else the rig file's)
    evaluate: Callable[[Path], Evaluation] | None = None  # the verdict, from the finished recording


@dataclass
class RunReport:
    duration: float
    bytes_out: dict[str, int]
    cycles_waited: int = 0
    core_timeouts: list[int] = field(default_factory=list)
    max_lateness: float = 0.0  # real time: how far behind the wall clock the loop fell (s)
    max_lateness_at: float = 0.0  # the rig time at which it did (s from the run's origin)
    tx_dropped: dict[str, int] = field(default_factory=dict)


class Rig:
    def __init__(self, spec: RigSpec, scenario: Scenario, workdir: Path, mcap: Path,
                 stage: Callable[[RobotDescription], Stage] | None = None) -> None:
        """`stage`: what the rig runs, made from the robot's description (default: the scenario's world,
        hil.world_stage; a replay's: hil.replay)."""
        self.spec, self.scenario, self.workdir = spec, scenario, workdir
        self.desc = description.load()
        self.profile = Profile()
        self.clock = RealtimeClock(spec.lead) if spec.realtime else LockstepClock()
        # real time: a kernel worker that hands a pty's bytes to its reader preempts the rig's busy
        # threads (and the children started below, which inherit the slice) at once (hil.delivery.fair_slice)
        self.slice_refused = set_slice(LONG_SLICE) if spec.realtime else "lockstep"
        mcap.parent.mkdir(parents=True, exist_ok=True)
        self.mcap = mcap
        self.recorder = RecorderProcess(mcap, chunk_size=spec.chunk_size, profile=self.profile)
        self._begun = False  # the scenario has begun (after the core's start-up)
        self._warm = False  # numba's kernels loaded (see Stage.warm_up)
        self._frozen = False  # real time: the heap moved out of the collector's reach (see run)
        self.stage = (WorldStage(self.desc, spec, scenario.policy(spec)) if stage is None
                      else stage(self.desc))
        self.world = self.stage.world
        self.truth = TruthCache(self.world, self.profile, self.recorder)
        self.links: list[SerialLink] = []
        self.actors: dict[tuple[str, str], Actor] = {}  # (fault family, target) -> what acts it (built)
        self.where: dict[str, Any] = {}  # device -> what the core opens (emulated devices)
        self.bus: Bus | None = None  # the emulated devices' CAN bus
        self.hub: CanHub | None = None  # its hub
        self.gate: CoreGate | None = None  # lockstep with the core: the rig's waits for it
        self.listener: BusListener | None = None  # a real bus, recorded
        self.deliveries: list[DeliveryProcess] = []  # real time: the delivery workers
        self.stopping = False  # set (e.g. by a signal handler) to end the run at the next event
        self._next_truth = 0.0  # world truth is recorded at the control rate
        self.core: CoreProcess | None = None
        self._start_core: Callable[[], CoreProcess] | None = None
        self.origin = 0.0  # world time from which a run's duration counts (see run)
        self.stagger = False  # the core's start-up: one device's bytes at a time (see serial_step)
        self._last_port_poll = -math.inf
        self._poller: select.poll | None = None  # the links' ports polled before a read (see _to_read)
        self._polled: dict[int, int] = {}  # their descriptors -> index in links
        self.startup: StartUp | None = None
        self._side: CoreSide | None = None  # the core's side, as start-up sees it (with `stagger`)
        self.core_exit: int | None = None
        self.telemetry = (TelemetrySink(workdir / "telemetry.sock", self.recorder) if spec.core else None)
        self.watch = RunWatch(self)  # a dead peer ends the run (hil.run_watch)
        try:
            self._build()
            # the faults are data, recorded with the run; a replay's are in the bytes it plays back
            self.faults = FaultRunner(Schedule(spec.faults if stage is None else ()), self._actor,
                                      self.recorder)
            if isinstance(self.clock, RealtimeClock):
                self.deliveries = on_time(self.links, self.clock)
        except BaseException:
            self.close()
            raise
        self.recorder.metadata("run", {"scenario": scenario.name, "seed": str(spec.seed),
                                       "rig": spec.file, "floor": spec.floor,
                                       "clock": "realtime" if spec.realtime else "lockstep",
                                       "emulated": " ".join(n for n in spec.devices if spec.emulated(n)),
                                       "long_slice": self.slice_refused or f"{LONG_SLICE * 1e3:g} ms",
                                       "mode": scenario.mode, "waypoints": json.dumps(scenario.waypoints),
                                       "laps": str(scenario.laps)})
        self.faults.record_schedule(0.0)

    # -- building ---------------------------------------------------------------------------------------
    def _builder(self) -> Build:
        spec = self.spec
        return Build(self.workdir, spec.seed, self.desc, self.recorder, self.clock.now, self.period,
                     self.world, self.truth, self._start_held, self.scenario.drive_command,
                     scripted=not spec.wait_for_core and not spec.core, links=self.links, where=self.where)

    def _build(self) -> None:
        b = self._builder()
        try:
            self.stage.build(b)
        finally:
            self._take(b)
        self._start_bus()

    def _take(self, b: Build) -> None:
        """What the devices were built into (also after a failure: `close` closes it)."""
        self.bus, self.listener, self.actors = b.bus, b.listener, b.actors
        self.hub = None if b.bus is None else b.bus.hub

    def _start_bus(self) -> None:
        if self.hub is not None:
            self._core_wait()
            self.hub.start()

    def _core_wait(self) -> None:
        """Lockstep with the core: it is the master, and its frames wait for their cycle's boundary."""
        if self.spec.wait_for_core:
            assert self.bus is not None and self.hub is not None
            self.gate = CoreGate(self.hub, self.bus.nodes, self.period, self.spec.cycle_lag,
                                 self.spec.core_timeout, self.telemetry, self.profile)

    def _actor(self, f: Fault) -> Actor:
        """Who acts a fault on this rig: a device emulated here (its line, its bus, its emulator)."""
        actor = self.actors.get((f.kind, f.target)) or self.actors.get((f.kind.partition(".")[0], f.target))
        if actor is None:
            raise ConfigError(self.spec.file, f"faults: {f.text()}",
                              f"nothing on this rig acts on {f.target!r} (a real device, or not emulated)")
        return actor

    @property
    def period(self) -> float:
        return 1.0 / self.desc.control.rate_hz

    def can_options(self) -> dict[str, Any]:
        """python-can options that join the rig's own bus (its hub)."""
        assert self.hub is not None
        return bus_config(self.hub.port)

    def ports(self) -> dict[str, str]:
        """Device name -> what a host opens for it (pty path, socket:// URL, Unix socket path)."""
        return {link.name: link.where for link in self.links}

    # -- running ----------------------------------------------------------------------------------------
    def attach_core(self, start: Callable[[], CoreProcess]) -> None:
        """How to start the core's process on this rig's configuration; `run` starts it at the rig
        file's core.start_at (the devices were switched on at 0, as on the robot) and, in lockstep,
        runs its start-up (hil.coreside.startup) before the first cycle."""
        self._start_core = start

    def next_event_time(self) -> float:
        """The next physics step or serial device event (control-cycle boundaries are the loop's)."""
        due = [n for n in (link.next_at for link in self.links) if n is not None]
        return float(min([self.world.t + self.world.dt, *due]))

    def event(self, t: float) -> int:
        """Everything due at t (the clock stands at t): a physics step if one is due, the serial devices,
        the CAN side, the truth record. Returns how many emissions were written."""
        world = self.world
        if self._begun:
            self.faults.step(t, self.origin)
        physics = t >= world.t + world.dt - 1e-12
        if physics:
            with self.profile.part("physics"):
                if self._begun or (self._start_core is None and self.core is None):
                    world.step()
                else:  # the core is starting: the world waits for it (it would drift meanwhile)
                    world.hold()
        written = self.serial_step(t)
        if physics:
            self.can_step(t)
            if t >= self._next_truth - 1e-9:
                self.stage.record_truth(t, self.truth, self.recorder)
                self._next_truth += self.period
        return written

    def run(self, duration: float | None = None) -> RunReport:
        """Run until world time `origin + duration` (default: the rig file's duration), every event up to
        it included; a later call goes on from there. `origin` is 0 without a core, else the time at
        which the scenario begins: the core's first cycle in lockstep, its start in real time. A core
        is started at core.start_at; in lockstep its start-up comes first (hil.coreside.startup), then the rig
        waits at each of the core's cycle boundaries for its answer."""
        clock, prof = self.clock, self.profile
        if not self._warm:
            self._warm = True
            self.stage.warm_up()
        if clock.realtime and not self._frozen:
            # a full collection scans the whole heap (world, emulators): 35 ms once made the loop fall 42 ms
            # behind. Frozen, what exists now is never scanned again; what the run allocates still is.
            gc.collect()
            gc.freeze()
            self._frozen = True
        if self._start_core is not None:
            self._power_on(self.spec.core_start_at)
            # the core's process is scheduled as on the robot, not with the rig's slice
            with kernel_default() if self.slice_refused is None else contextlib.nullcontext():
                self.core, self._start_core = self._start_core(), None
            core_slice = get_slice(self.core.proc.pid)
            self.recorder.json("/rig/scheduling", self.world.t, {
                "rig_slice_ms": None if (rs := get_slice()) is None else rs * 1e3,
                "core_slice_ms": None if core_slice is None else core_slice * 1e3})
            self.origin = self.spec.core_start_at
        if self.core is not None and self.gate is not None and self.startup is None:
            assert self.telemetry is not None
            self._side = CoreSide(self.core, self.telemetry, self.links, self.hub)
            self.startup = StartUp(self, self._side, self.clock, self.spec.core_startup_timeout)
            self.stagger = True
            try:
                r = self.startup.run()
            finally:
                self.stagger = False
            self.recorder.json("/rig/startup", r.t, self.startup.record())
            self.origin = r.first_cycle
            side = self._side
            self.gate.cycling(r.first_cycle, self.links,
                              lambda written: side.wait_idle(self.spec.core_timeout, written))
        length = self.spec.duration if duration is None else duration
        end = self.origin + length if self.gate is None else self.gate.end(self.origin + length)
        # real time with a core: its start-up runs on the wall clock; the scenario begins at its `cycling`
        starting = self.core is not None and self.gate is None and self.startup is None
        if starting:
            end, deadline = math.inf, time.monotonic() + self.spec.core_startup_timeout
        self._begun = not starting
        report = RunReport(end, {})
        clock.start()
        last_poll = -math.inf
        written = 0  # emissions of the last event (the core gate's idle check waits for them to land)
        datagrams: select.poll | None = None  # the telemetry socket, polled (see below)
        while True:
            if starting:
                assert self.core is not None and self.telemetry is not None
                if self.telemetry.cycling() is not None:
                    starting, self._begun = False, True
                    self.origin = clock.now()
                    end = self.origin + length
                elif not self.core.running() or time.monotonic() > deadline:
                    raise StartUpError(f"the core did not start cycling (exit status "
                                       f"{self.core.proc.poll()}):\n{self.core.tail()}")
            t_cycle = math.inf if self.gate is None or self.gate.waiting else self.gate.boundary()
            t = min(self.next_event_time(), t_cycle)
            if t > end + 1e-9 or self.stopping:  # every event up to the end, the end included
                break
            if clock.realtime:  # the wait for the wall clock
                with prof.part("pacing"):
                    clock.advance(t)
            else:  # lockstep: only sets the time (a part here cost more than the call, per event)
                clock.advance(t)
            if (late := clock.lateness()) > report.max_lateness:
                report.max_lateness, report.max_lateness_at = late, t - self.origin
            self.watch.check()  # before any wait on a peer: a dead one ends the run here
            if self.gate is not None and t == t_cycle:
                # unanswered: the core waits for its inputs; time runs an event before it is asked again
                self.gate.answer(clock.now(), written > 0)
                written = 0
                continue
            written = self.event(t)
            if self.gate is not None:
                self.gate.waiting = False
            # the core's datagrams wait in a queue of net.unix.max_dgram_qlen (10): a look each
            # millisecond of wall time keeps up with any rate it sends at, and costs no syscall per event;
            # the look is a poll() (most find nothing: a failed recv and a profile part cost more)
            if self.telemetry is not None and (now := time.monotonic()) - last_poll >= TELEMETRY_POLL:
                last_poll = now
                if datagrams is None:
                    datagrams = select.poll()
                    datagrams.register(self.telemetry.fileno(), select.POLLIN)
                if datagrams.poll(0):
                    with prof.part("core telemetry"):
                        self.telemetry.poll()
        for d in self.deliveries:
            d.flush()  # every emission up to the end is on its port, at its time
        report.duration = self.world.t
        report.bytes_out = {link.name: link.bytes_out for link in self.links}
        report.tx_dropped = {link.name: link.port.tx_dropped for link in self.links}
        if self.gate is not None:
            record = self.gate.record()
            report.cycles_waited, report.core_timeouts = record["cycles"], record["timeouts"]
            self.recorder.json("/rig/core_wait", self.world.t, record)
        return report

    def _start_held(self) -> bool:
        """The handle's start button, as the scenario's user presses it (only once the run has begun)."""
        p = self.scenario.start_press
        return p is not None and self._begun and 0.0 <= self.world.t - (self.origin + p) < START_HOLD

    def _power_on(self, until: float) -> None:
        """The devices' time before the core starts: they boot, stream, fill their buffers."""
        self.clock.start()
        while (t := self.next_event_time()) <= until + 1e-9 and not self.stopping:
            self.clock.advance(t)
            self.event(t)

    def serial_step(self, t: float) -> int:
        """Poll every port, step the devices that are due, write their emissions in time order across
        devices (ties by device order); how many were written."""
        out = []
        # a port is read at most once per PORT_POLL of wall time while cycling: a host's bytes wait that
        # much longer, and the loop makes no failed read per port and event (start-up reads every time)
        now = time.monotonic()
        poll = self.stagger or now - self._last_port_poll >= PORT_POLL
        read: list[bool] = []
        if poll:
            self._last_port_poll = now
            read = self._to_read()
        for i, link in enumerate(self.links):
            polled = poll and read[i]
            if not (polled or link.due(t)):
                continue  # nothing for it now (most events are another device's)
            if self.gate is not None:
                self.gate.before_write(link, t)
            with self.profile.part(link.part):
                if polled:
                    link.poll(t)
                if link.due(t):
                    out += [(e.t, i, e) for e in link.step(t)]
                    link.refresh()
        out.sort(key=lambda x: (x[0], x[1]))
        last = None
        for _, i, e in out:
            if self.stagger and last is not None and last != i:
                # start-up: the core takes each device's bytes before the next device's, so the order
                # in which it sees each stream's first sample (its clock offset) is the same every run
                assert self._side is not None
                self._side.wait_idle(self.spec.core_timeout)
            with self.profile.part(self.links[i].part):
                self.links[i].write(e, t)
            last = i
        return len(out)

    def _to_read(self) -> list[bool]:
        """Which links' ports to read now: one poll() of those a read finds bytes on only when readable
        (ptys: a failed read per port and event cost more than the emulators' steps), every other one."""
        if self._poller is None:
            self._poller = select.poll()
            for i, link in enumerate(self.links):
                if link.port.POLL_BEFORE_READ:
                    self._poller.register(link.port.fileno(), select.POLLIN)
                    self._polled[link.port.fileno()] = i
        read = [not link.port.POLL_BEFORE_READ for link in self.links]
        for fd, _ in self._poller.poll(0):
            read[self._polled[fd]] = True
        return read

    def can_step(self, t: float) -> None:
        """The CAN side at t: the scripted master's frames, the bus, both drives with the world's wheel
        state, the bus again; the drives' torques go to the world's wheels."""
        if self.bus is None:
            return
        with self.profile.part("hub"):
            self.bus.step(t)

    # -- teardown ---------------------------------------------------------------------------------------
    def close(self) -> None:
        """Always leaves a finished recording (the core is stopped first: its last words are recorded)."""
        if self.core is not None:
            self._stop_core()
        if self.hub is not None:
            self.hub.stop()
            self.hub = None
        if self.listener is not None:
            self.listener.close()
            self.listener = None
        for d in self.deliveries:
            d.close()
        self.deliveries = []
        for link in self.links:
            link.port.close()
        self.links = []
        if self.telemetry is not None:
            self.telemetry.close()
            self.telemetry = None
        self.recorder.finish()
        self.world.close()
        if self.slice_refused is None:
            set_slice(0.0)  # the kernel's default again for the calling thread
        if self._frozen:
            gc.unfreeze()

    def _stop_core(self) -> None:
        """SIGTERM; its quick stop goes on the bus unheld and its last telemetry (`stopped`) is recorded."""
        assert self.core is not None
        core, self.core = self.core, None
        core.proc.terminate()
        deadline = time.monotonic() + 10.0
        if self.hub is not None:
            self.hub.hold = False
            self.hub.release()
        while core.running() and time.monotonic() < deadline:
            if self.telemetry is not None:
                self.telemetry.poll()
            time.sleep(0.005)
        self.core_exit = core.stop()
        if self.telemetry is not None:
            self.telemetry.poll()

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
