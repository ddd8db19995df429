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
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from core import description
from core.drivers.stargazer import LandmarkMap
from core.rotations import matrix_to_quat
from firmware_emulators.cia402 import Cia402Drive, MotorParams
from firmware_emulators.encoder_board import EncoderBoard
from firmware_emulators.kinect import KinectEmulator
from firmware_emulators.kinect import sense as kinect_sense
from firmware_emulators.mti import MtiEmulator
from firmware_emulators.stargazer import StarGazer
from firmware_emulators.utm30lx import Utm30lx
from hil import truth_adapters as ta
from hil.bus_listener import BusListener
from hil.canhub import BusFrame, CanHub, Fate, bus_config
from hil.clock import LockstepClock, RealtimeClock
from hil.core_process import CoreProcess
from hil.cycle_wait import CycleWait
from hil.delivery_process import DeliveryProcess
from hil.devices import DriveNode, KinectLink, LaserLink, SerialLink, drive_inputs, on_time
from hil.fair_slice import LONG_SLICE, get_slice, kernel_default, set_slice
from hil.profile import Profile
from hil.pty import PtyPort
from hil.recorder import Records
from hil.recorder_process import RecorderProcess
from hil.rigfile import RigSpec
from hil.scripted_master import Command, ScriptedMaster
from hil.startup import StartUp, StartUpError, wait_idle
from hil.tcp import TcpPort
from hil.telemetry_sink import TelemetrySink
from hil.unix_socket import UnixSocketServer
from pybullet_world.policy import UserPolicy
from pybullet_world.world import World

NODES = (1, 2)  # left, right (docs/can.md)
LASER_FOV = (-3 * math.pi / 4, 3 * math.pi / 4)  # the world's 1081 rays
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


class CanRecording:
    """Hub observer -> the recorder: every frame on the wire at its bus time (the end of its frame, as a
    controller stamps it), with its wire time; a corrupted frame is recorded as the error frame it was."""

    def __init__(self, recorder: Records) -> None:
        self.recorder = recorder

    def record(self, f: BusFrame) -> None:
        if f.fate in (Fate.RELAYED, Fate.CORRUPTED):
            self.recorder.can(f.end, f.can_id, b"" if f.error else f.data, is_extended_id=f.extended,
                              is_error_frame=f.error, wire_time=f.end - f.start)


class TruthCache:
    """The world's truth at the last physics step, each getter computed at most once per step."""

    def __init__(self, world: World, profile: Profile, recorder: Records) -> None:
        self.world, self.profile, self.recorder = world, profile, recorder
        self._t = -1.0
        self._memo: dict[Any, Any] = {}

    def get(self, key: Any, compute: Callable[[], Any], part: str = "truth") -> Any:
        if self._t != self.world.t:
            self._t, self._memo = self.world.t, {}
        if key not in self._memo:
            with self.profile.part(part):
                self._memo[key] = compute()
        return self._memo[key]

    def laser(self) -> np.ndarray:
        def scan() -> np.ndarray:
            truth = self.world.laser()
            self.recorder.laser(truth.t, "/truth/laser", "laser", *LASER_FOV, truth.ranges)
            return ta.laser(truth)
        return self.get("laser", scan, "laser")  # type: ignore[no-any-return]

    def depth(self, width: int, height: int) -> Any:
        return self.get(("depth", width, height), lambda: self.world.depth(width, height), "depth")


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
    def __init__(self, spec: RigSpec, scenario: Scenario, workdir: Path, mcap: Path) -> None:
        self.spec, self.scenario, self.workdir = spec, scenario, workdir
        self.desc = description.load()
        self.profile = Profile()
        self.clock = RealtimeClock(spec.lead) if spec.realtime else LockstepClock()
        # real time: a kernel worker that hands a pty's bytes to its reader preempts the rig's busy
        # threads (and the children started below, which inherit the slice) at once (hil.fair_slice)
        self.slice_refused = set_slice(LONG_SLICE) if spec.realtime else "lockstep"
        mcap.parent.mkdir(parents=True, exist_ok=True)
        self.mcap = mcap
        self.recorder = RecorderProcess(mcap, chunk_size=spec.chunk_size, profile=self.profile)
        self._begun = False  # the scenario has begun (after the core's start-up)
        self._warm = False  # numba's kernels loaded (see _warm_up)
        self._frozen = False  # real time: the heap moved out of the collector's reach (see run)
        self.world = self._make_world()
        self.truth = TruthCache(self.world, self.profile, self.recorder)
        self.world.scene()  # built now (and numba's kernels loaded), not inside the first step
        self.links: list[SerialLink] = []
        self.hub: CanHub | None = None
        self.drives: list[DriveNode] = []
        self.master: ScriptedMaster | None = None
        self.cycle_wait: CycleWait | None = None
        self.listener: BusListener | None = None  # a real bus, recorded
        self.deliveries: list[DeliveryProcess] = []  # real time: the delivery workers
        self.stopping = False  # set (e.g. by a signal handler) to end the run at the next event
        self._next_truth = 0.0  # world truth is recorded at the control rate
        self._next_cycle = 1  # the next control cycle the core must answer (core wait)
        self._first_cycle = self.period  # T_1 = its boundary; with the core attached, from `cycling`
        self.core: CoreProcess | None = None
        self._start_core: Callable[[], CoreProcess] | None = None
        self.origin = 0.0  # world time from which a run's duration counts (see run)
        self._frame_gate = False  # lockstep with the core: a Kinect frame waits for the last one's body
        self.stagger = False  # the core's start-up: one device's bytes at a time (see serial_step)
        self._last_port_poll = -math.inf
        self.frame_gate_timeouts = 0
        self.startup: StartUp | None = None
        self.core_exit: int | None = None
        self.telemetry = (TelemetrySink(workdir / "telemetry.sock", self.recorder) if spec.core else None)
        try:
            self._build()
            if isinstance(self.clock, RealtimeClock):
                self.deliveries = on_time(self.links, self.clock)
        except BaseException:
            self.close()
            raise
        self.recorder.metadata("run", {"scenario": scenario.name, "seed": str(spec.seed),
                                       "rig": spec.file, "floor": spec.floor,
                                       "clock": "realtime" if spec.realtime else "lockstep",
                                       "long_slice": self.slice_refused or f"{LONG_SLICE * 1e3:g} ms"})
        # The fault schedule is data, recorded with the run (none yet: the fault campaign comes later).
        self.recorder.json("/faults/schedule", 0.0, {"faults": []})

    # -- building ---------------------------------------------------------------------------------------
    def _make_world(self) -> Any:
        return World(self.desc, floor=self.spec.floor, seed=self.spec.seed,
                     policy=self.scenario.policy(self.spec))

    def _serial(self, name: str, device: Any, truth: Callable[[], Any],
                link: type[SerialLink] = SerialLink) -> None:
        if name == "laser" and self.spec.devices[name].options["transport"] == "ethernet":
            tcp = TcpPort("127.0.0.1", int(self.spec.devices[name].options["tcp_port"]))
            port: Any = tcp
            where = "socket://{}:{}".format(*tcp.address)
        else:
            pty = PtyPort(self.workdir / f"tty-{name}")
            port, where = pty, str(pty.link)
        self.links.append(link(name, device, port, truth, self.recorder, where))

    def _build(self) -> None:
        spec, seed, w, tr = self.spec, self.spec.seed, self.world, self.truth
        if spec.emulated("mti"):
            mti = MtiEmulator(spec.devices["mti"].options["model"], seed=seed)
            self._serial("mti", mti, lambda: ta.mti(tr.get("imu", w.imu)))
        if spec.emulated("encoders"):
            self._serial("encoders", EncoderBoard(seed=seed + 1),
                         lambda: ta.encoders(tr.get("joints", w.joints), start=self._start_held()))
        if spec.emulated("laser"):
            self._serial("laser", Utm30lx(seed=seed + 2), tr.laser, LaserLink)
        if spec.emulated("stargazer"):
            marks = LandmarkMap.load()
            mount = self.desc.stargazer.xyz
            sg = StarGazer(list(marks.landmarks.values()), mount_xy=(float(mount[0]), float(mount[1])),
                           seed=seed + 3,
                           missed_calc_stops=spec.devices["stargazer"].options["missed_calc_stops"])
            self._serial("stargazer", sg, lambda: ta.stargazer(tr.get("pose", w.pose)))
        if spec.emulated("kinect"):
            sock = UnixSocketServer(self.workdir / "kinect.sock")
            self.links.append(KinectLink("kinect", KinectEmulator(seed + 4), sock, lambda: None,
                                         self.recorder, str(sock.path), render=tr.depth))
        if spec.emulated("drives"):
            self._build_can()
        elif spec.devices["drives"].options["record"]:
            where = spec.devices["drives"].where
            assert isinstance(where, dict)
            self.listener = BusListener(where, self.recorder, self.clock.now)

    def _build_can(self) -> None:
        d = self.desc
        self.hub = CanHub(0, bitrate=int(self.spec.devices["drives"].options["bitrate"]),
                          clock=self.clock.now, stepped=True)
        self._can_recording()
        params = MotorParams(rated_power=d.motor.rated_power, rated_torque=d.motor.rated_torque,
                             peak_torque=d.motor.peak_torque, max_speed_rpm=d.motor.max_speed_rpm,
                             encoder_counts=d.motor.encoder_counts, gear_ratio=d.base.gear_ratio)
        self.drives = [DriveNode(Cia402Drive(n, params), self.hub.attach())
                       for n in NODES]
        if not self._core_wait() and not self.spec.core:  # no core: a scripted master drives them
            self.master = ScriptedMaster(self.hub.attach(), self.scenario.drive_command,
                                         period=self.period, nodes=NODES, wheel_radius=d.base.wheel_radius,
                                         track_width=d.base.track_width, gear_ratio=d.base.gear_ratio,
                                         counts=d.motor.encoder_counts)
        self.hub.start()

    def _can_recording(self) -> None:
        assert self.hub is not None
        self.hub.add_recorder(CanRecording(self.recorder))

    def _core_wait(self) -> bool:
        """Lockstep with the core: it is the master, and its frames wait for their cycle's boundary."""
        if not self.spec.wait_for_core:
            return False
        assert self.hub is not None
        self.cycle_wait = CycleWait(NODES)
        self.hub.arrival_observers.append(self.cycle_wait.arrived)
        self.hub.hold = True
        return True

    @property
    def period(self) -> float:
        return 1.0 / self.desc.control.rate_hz

    def can_options(self) -> dict[str, Any]:
        """python-can options that join the rig's bus."""
        if self.hub is not None:
            return bus_config(self.hub.port)
        where = self.spec.devices["drives"].where
        assert isinstance(where, dict)
        return where

    def ports(self) -> dict[str, str]:
        """Device name -> what a host opens for it (pty path, socket:// URL, Unix socket path)."""
        return {link.name: link.where for link in self.links}

    # -- running ----------------------------------------------------------------------------------------
    def attach_core(self, start: Callable[[], CoreProcess]) -> None:
        """How to start the core's process on this rig's configuration; `run` starts it at the rig
        file's core.start_at (the devices were switched on at 0, as on the robot) and, in lockstep,
        runs its start-up (hil.startup) before the first cycle."""
        self._start_core = start

    def next_event_time(self) -> float:
        """The next physics step or serial device event (control-cycle boundaries are the loop's)."""
        due = [n for n in (link.next_at for link in self.links) if n is not None]
        return float(min([self.world.t + self.world.dt, *due]))

    def event(self, t: float) -> int:
        """Everything due at t (the clock stands at t): a physics step if one is due, the serial devices,
        the CAN side, the truth record. Returns how many emissions were written."""
        world = self.world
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
                self._record_truth(t)
                self._next_truth += self.period
        return written

    def run(self, duration: float | None = None) -> RunReport:
        """Run until world time `origin + duration` (default: the rig file's duration), every event up to
        it included; a later call goes on from there. `origin` is 0 without a core, else the time at
        which the scenario begins: the core's first cycle in lockstep, its start in real time. A core
        is started at core.start_at; in lockstep its start-up comes first (hil.startup), then the rig
        waits at each of the core's cycle boundaries for its answer."""
        clock, prof = self.clock, self.profile
        if not self._warm:
            self._warm_up()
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
        if self.core is not None and self.cycle_wait is not None and self.startup is None:
            self.startup = StartUp(self, self.spec.core_startup_timeout)
            r = self.startup.run()
            self.recorder.json("/rig/startup", r.t, self.startup.record())
            self._first_cycle = self.origin = r.first_cycle
            self.cycle_wait.restart()
            self._frame_gate = True  # see serial_step
            for link in self.links:
                if isinstance(link, KinectLink):
                    link.last_frame_us = None  # start-up's frames were taken before `cycling` (StartUp)
        length = self.spec.duration if duration is None else duration
        end = self._end(self.origin + length)
        # real time with a core: its start-up runs on the wall clock; the scenario begins at its `cycling`
        starting = self.core is not None and self.cycle_wait is None and self.startup is None
        if starting:
            end, deadline = math.inf, time.monotonic() + self.spec.core_startup_timeout
        self._begun = not starting
        report = RunReport(end, {})
        clock.start()
        last_poll = -math.inf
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
            t_cycle = self._boundary(self._next_cycle) if self.cycle_wait is not None else math.inf
            t = min(self.next_event_time(), t_cycle)
            if t > end + 1e-9 or self.stopping:  # every event up to the end, the end included
                break
            with prof.part("pacing"):
                clock.advance(t)
            if (late := clock.lateness()) > report.max_lateness:
                report.max_lateness, report.max_lateness_at = late, t - self.origin
            if t == t_cycle and self.cycle_wait is not None:
                # The core answers cycle k with its SYNC and RPDOs once its inputs are complete up to T_k,
                # which they are, whatever the streams' phases, by T_k + cycle_lag; the hub held them
                # (and whatever the core sent before them), and they go on the wire now, at that time.
                with prof.part("core wait"):
                    self.cycle_wait.wait(self._next_cycle, self.spec.core_timeout)
                assert self.hub is not None
                self.hub.release(self.cycle_wait.end(self._next_cycle))
                self._next_cycle += 1
                continue
            self.event(t)
            # the core's datagrams wait in a queue of net.unix.max_dgram_qlen (10): a look each
            # millisecond of wall time keeps up with any rate it sends at, and costs no syscall per event
            if self.telemetry is not None and (now := time.monotonic()) - last_poll >= TELEMETRY_POLL:
                last_poll = now
                with prof.part("core telemetry"):
                    self.telemetry.poll()
        for d in self.deliveries:
            d.flush()  # every emission up to the end is on its port, at its time
        report.duration = self.world.t
        report.bytes_out = {link.name: link.bytes_out for link in self.links}
        report.tx_dropped = {link.name: int(getattr(link.port, "tx_dropped", 0)) for link in self.links}
        if self.cycle_wait is not None:
            report.cycles_waited = self._next_cycle - 1
            report.core_timeouts = list(self.cycle_wait.timeouts)
            self.recorder.json("/rig/core_wait", self.world.t, {
                "cycles": report.cycles_waited, "timeouts": report.core_timeouts,
                "frame_gate_timeouts": self.frame_gate_timeouts,
                # the core's frames on the bus by the end: the start-up's and the cycles waited for (its
                # later ones, released as it stops, share the last boundary's bus time)
                "frames": None if self.hub is None else self.hub.released})
        return report

    def _boundary(self, cycle: int) -> float:
        """When the lockstep rig waits for the core's answer to its `cycle`-th cycle (from 1): T_k + lag."""
        return self._first_cycle + (cycle - 1) * self.period + self.spec.cycle_lag

    def _end(self, until: float) -> float:
        """A run's end. Waiting for the core, the last cycle boundary by `until`: nothing happens after the
        last cycle waited for, so a recording's length is its number of cycles, and its replay, run for as
        many, ends at the same event (from the core's telemetry it once waited for one more)."""
        if self.cycle_wait is None:
            return until
        last = math.floor((until - self._boundary(1)) / self.period + 1e-6) + 1
        return self._boundary(last) if last >= self._next_cycle else until

    def _start_held(self) -> bool:
        """The handle's start button, as the scenario's user presses it (only once the run has begun)."""
        p = self.scenario.start_press
        return p is not None and self._begun and 0.0 <= self.world.t - (self.origin + p) < START_HOLD

    def _warm_up(self) -> None:
        """Compile (or load from numba's cache) the ray casting and the Kinect's sensing kernels before
        the first run and the core's start: compiled at their first use, inside its start-up in a fresh
        checkout, they held the rig for seconds while the core's reply timeouts ran out, and in real time
        the first frame (33 ms) made the loop late. Draws from no device's generator."""
        self._warm = True
        self.world.laser()
        for width, height in ((320, 240), (640, 480)):
            kinect_sense(ta.kinect(self.world.depth(width, height)).depth, np.random.default_rng(0))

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
        if poll:
            self._last_port_poll = now
        for i, link in enumerate(self.links):
            if not (poll or link.due(t)):
                continue  # nothing for it now (most events are another device's)
            # OpenNI2 keeps only a stream's newest frame: one written before the core has taken the last
            # would replace it in some runs and not in others. The core publishes each frame's body
            # (/core/body) as it takes it.
            if (self._frame_gate and isinstance(link, KinectLink) and link.due(t)
                    and link.last_frame_us is not None):
                assert self.telemetry is not None
                with self.profile.part("core wait"):
                    if not self.telemetry.wait_frame(link.last_frame_us, self.spec.core_timeout):
                        self.frame_gate_timeouts += 1
            with self.profile.part(link.part):
                if poll:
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
                wait_idle(self, self.spec.core_timeout)
            with self.profile.part(self.links[i].part):
                self.links[i].write(e, t)
            last = i
        return len(out)

    def can_step(self, t: float) -> None:
        """The CAN side at t: the scripted master's frames, the bus, both drives with the world's wheel
        state, the bus again; the drives' torques go to the world's wheels."""
        if self.hub is None:
            return
        with self.profile.part("hub"):
            if self.master is not None:
                self.master.step(t)
            self.hub.run_bus()
            inputs = drive_inputs(self.truth.get("wheels", self.world.wheels))
            for dn, (speed, load) in zip(self.drives, inputs, strict=True):
                dn.step(t, speed, load)
            self.hub.run_bus()
            self.world.robot.set_wheel_torques(*ta.wheel_torques(*(dn.wheel_torque() for dn in self.drives)))

    def _record_truth(self, t: float) -> None:
        w, rec = self.world, self.recorder
        pose = self.truth.get("pose", w.pose)
        imu = self.truth.get("imu", w.imu)
        qr = matrix_to_quat([float(v) for v in np.asarray(pose.rotation).ravel()])
        xyzw = (qr[1], qr[2], qr[3], qr[0])
        rec.transform(t, "world", "robot", pose.position, xyzw)
        rec.pose(t, "/truth/robot", "world", pose.position, xyzw)
        joints = self.truth.get("joints", w.joints)
        wheels = self.truth.get("wheels", w.wheels)
        rec.json("/truth/state", t, {
            "theta": [float(v) for v in joints.theta],
            "imu": {"specific_force": [float(v) for v in imu.specific_force],
                    "angular_rate": [float(v) for v in imu.angular_rate]},
            "wheels": {side: {"angle": s.angle, "speed": s.speed, "torque": s.torque, "load": s.load}
                       for side, s in (("left", wheels.left), ("right", wheels.right))},
            "robot": {"x": pose.x, "y": pose.y, "yaw": pose.yaw}})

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
