"""The core's production loop: devices -> one time base -> fusion, tracker, outputs -> navigation -> drives.

Threads: one reader per device (core.readers) hands device-stamped samples to this main thread, which
maps them onto the encoder board's clock (core.timebase), holds them in timestamp order and runs control
cycle k at T_k = first + k / rate_hz when every active stream is complete up to T_k (core.cycle). A
cycle sees exactly the samples stamped before T_k, so its result never depends on which port delivered
first. Wall-clock time is read only for the stream-lost timeout (a port timeout) and to measure CPU.
"""

from __future__ import annotations

import contextlib
import heapq
import itertools
import math
import queue
import threading
import time
from dataclasses import dataclass
from typing import Any

from core.app_config import CoreConfig
from core.app_report import CycleSnapshot, Measured, body_message, cycle_message, drive_state
from core.controller import Command
from core.cycle import CycleGate, Stream
from core.drivers import kinect
from core.drivers.cia402 import state_name
from core.drivers.encoder_board import EncoderBoardDriver, EncoderSample
from core.drivers.hokuyo import HokuyoLaser, LaserScan
from core.drivers.kinect import KinectDriver, KinectError
from core.drivers.mti import ImuSample, MtiDriver
from core.drivers.serialport import open_port
from core.drivers.stargazer import StarGazerDriver, StarGazerFix
from core.drives import DifferentialDrives, DriveStatus
from core.ekf import HandEkf
from core.fusion import HandFusion
from core.navigation import Navigation
from core.outputs import Output, OutputRules, Skeleton
from core.readers import (
    Crashed,
    Failed,
    Fatal,
    Reader,
    Ready,
    Report,
    Samples,
    encoder_reader,
    kinect_reader,
    laser_reader,
    mti_reader,
    stargazer_reader,
)
from core.skeleton_coast import SkeletonCoast
from core.telemetry import BODY, CYCLE, EVENT, Telemetry
from core.timebase import MASTER, TimeBase
from core.upper_body import UpperBody
from core.upper_body import load_kernels as load_tracker_kernels

ORDER = {"imu": 0, "encoders": 1, "kinect": 2, "laser": 3, "stargazer": 4}  # equal timestamps
SKELETON_MAX_AGE = 0.2  # s of core time: an older skeleton is no skeleton (six Kinect frames)


class StartupError(RuntimeError):
    """A device could not be opened or configured; the message names it."""


class ReaderCrashed(RuntimeError):
    """A reader thread raised what no device raises (its cause): for core.__main__'s last-resort handler."""


def _vec(a: Any) -> tuple[float, float, float]:
    return (float(a[0]), float(a[1]), float(a[2]))


@dataclass
class Latest:
    body: UpperBody | None = None
    body_t: float = -math.inf
    scan: LaserScan | None = None
    fix: StarGazerFix | None = None
    encoders: EncoderSample | None = None
    trims: int = 0
    incomplete_linkage: int = 0  # linkage samples with an unusable channel (not given to the fusion)


class CoreApp:
    def __init__(self, config: CoreConfig, telemetry: Telemetry, stop: threading.Event) -> None:
        """`stop` (set by SIGTERM/SIGINT) ends the start-up as well as the loop."""
        self.cfg = config
        self.stop = stop
        self.desc = config.description
        self.telemetry = telemetry
        self.reports: queue.Queue[Report] = queue.Queue()
        self.stop_readers = threading.Event()
        self.readers: dict[str, Reader] = {}
        self.facts: dict[str, Any] = {}
        self.time = TimeBase()
        self.fusion = HandFusion(self.desc)
        self.rules = OutputRules(self.desc.user, self.desc.outputs)
        self.navigation: Navigation | None = None  # made with the drives (their geometry and signs)
        self.drives: DifferentialDrives | None = None
        self.gate: CycleGate | None = None
        self.streams: dict[str, Stream] = {}
        self.pending: list[tuple[float, int, int, str, Any]] = []
        self._seq = itertools.count()
        self.latest = Latest()
        self.coast = SkeletonCoast(config.timing.skeleton_coast)  # the user carried on the hand while lost
        self.measured = Measured()
        self.t = 0.0  # core time of the latest cycle (or the newest master sample before the first)
        self.stalled = False
        self.drives_starting = False  # from the first command to the drives on
        self._closers: list[Any] = []

    # ------------------------------------------------------------------------------------- start-up
    def event(self, what: str, **data: Any) -> None:
        self.telemetry.publish(EVENT, self.t, {"event": what, **data})

    def open(self) -> None:
        """Drives first (their table is checked before anything opens), then the serial ports; each
        device is configured in its reader thread. Raises ConfigError or StartupError."""
        cfg, out, stop = self.cfg, self.reports, self.stop_readers
        self.drives = DifferentialDrives.from_config(cfg.drives, self.desc)
        self._closers.append(self.drives.close)
        self.navigation = Navigation(cfg.mode, cfg.navigation, cfg.course, self.desc.control, cfg.gains,
                                     self.drives.geometry, self.drives.signs)

        def port(key: str, url: str, baudrate: int, timeout: float) -> Any:
            p = open_port(url, baudrate, key=key, timeout=timeout)
            self._closers.append(p.close)
            return p

        try:
            e = cfg.encoders
            enc = EncoderBoardDriver(port("encoders.port", e.port, e.baudrate, e.read_timeout),
                                     self.desc.linkage.joints, rate_hz=round(self.desc.encoder_rate_hz))
            self._add(encoder_reader(enc, out, stop), 1.0 / self.desc.encoder_rate_hz)
            if cfg.imu is not None:
                i = cfg.imu
                mti = MtiDriver(port("imu.port", i.port, i.baudrate, i.read_timeout),
                                rate_hz=self.desc.imu_rate_hz)
                self._add(mti_reader(mti, i.model, out, stop), 1.0 / self.desc.imu_rate_hz)
            if cfg.laser is not None:
                dev, lc = cfg.laser
                laser = HokuyoLaser(port("laser.port", dev.port, dev.baudrate, dev.read_timeout), lc.fov,
                                    cluster=lc.cluster, reply_reads=lc.reply_reads)
                self._add(laser_reader(laser, out, stop), 0.025)  # corrected from PP's SCAN when ready
            if cfg.stargazer is not None:
                dev, sc = cfg.stargazer
                sg = StarGazerDriver(port("stargazer.port", dev.port, dev.baudrate, dev.read_timeout),
                                     sc.landmarks, sc.mount_xy, mark_type=sc.mark_type, byte_gap=sc.byte_gap,
                                     calc_stop_tries=sc.calc_stop_tries, reply_reads=sc.reply_reads)
                self._add(stargazer_reader(sg, out, stop), 0.1)
        except OSError as exc:  # PortError names the key
            raise StartupError(str(exc)) from None
        if cfg.kinect is not None:
            kc, k = cfg.kinect, self.desc.kinect
            try:  # here, on the main thread, before the reader's thread enters it (see kinect.initialize)
                kinect.initialize(kc.openni2)
            except KinectError as exc:
                raise StartupError(f"{kc.file}: kinect.{exc}") from None
            reader = kinect_reader(lambda: KinectDriver.open(kc), k.rotation, k.translation,
                                   -float(self.desc.linkage.mount[2]), out, stop)
            self._add(reader, 1.0 / k.rate_hz)

    def load_kernels(self) -> None:
        """Compile (first run of a checkout, ~15 s for the EKF, ~20 s for the tracker) or load the EKF's and
        the upper-body tracker's numba kernels now, on a scratch filter, not inside the first control
        cycle (or the first depth frame) while every stream queues up behind it."""
        scratch = HandEkf(self.desc.ekf, self.desc.imu_rate_hz)
        scratch.initialise((0.5, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        scratch.predict((0.0, 0.0, 9.8), (0.0, 0.0, 0.0), 0.01)
        scratch.update((0.5, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
        load_tracker_kernels()

    def _add(self, reader: Reader, period: float) -> None:
        self.readers[reader.stream] = reader
        self.streams[reader.stream] = Stream(period)

    def configure(self) -> None:
        """Start every reader (each configures its device), wait until all are ready, then the drives."""
        self.load_kernels()
        for reader in self.readers.values():
            reader.start()
        # wall clock: a bound on how long the devices may take to answer (a port timeout)
        deadline = time.monotonic() + self.cfg.timing.startup_timeout
        waiting = set(self.readers)
        while waiting and not self.stop.is_set():
            left = deadline - time.monotonic()
            if left <= 0:
                raise StartupError(f"not configured within timing.startup_timeout = "
                                   f"{self.cfg.timing.startup_timeout} s: {', '.join(sorted(waiting))}")
            try:
                r = self.reports.get(timeout=min(left, 0.1))
            except queue.Empty:
                continue
            if isinstance(r, Fatal):
                raise StartupError(f"{r.stream}: {r.error}")
            if isinstance(r, Ready):
                waiting.discard(r.stream)
                self.facts[r.stream] = r.facts
                self.event("device_ready", stream=r.stream, device=r.facts)
            self._handle(r, time.monotonic())  # wall clock: the master's port timeout only
        imu = self.facts.get("imu")
        if imu:
            self.streams["imu"].period = 1.0 / float(imu["rate_hz"])
        laser = self.facts.get("laser")
        if laser:
            self.streams["laser"].period = float(laser["period_ms"]) / 1000.0
        while self.time.master_newest == -math.inf and not self.stop.is_set():  # the time base's master
            if time.monotonic() > deadline:
                raise StartupError("no sample from the encoder board (the time base) within "
                                   f"timing.startup_timeout = {self.cfg.timing.startup_timeout} s")
            self._drain(0.05)
        if self.stop.is_set():
            return
        self.t = self.time.master_newest
        assert self.drives is not None
        self.drives_starting = True
        self.drives.start(self.t)
        # read back by SDO: the TPDOs carry the state only from the first cycle's SYNC on
        self.event("drives_ready", drives={side: {"node": c.node_id, "state": state_name(c.statusword())}
                                           for side, c in zip(("left", "right"), self.drives.clients,
                                                              strict=True)})
        self._drain(0.0)  # what came in while the drives started: the grid starts after it, no burst
        period = 1.0 / self.desc.control.rate_hz
        self.gate = CycleGate(period, math.ceil(self.time.master_newest / period + 1.0) * period,
                              master=MASTER, wait=self.cfg.timing.stream_wait)
        now = time.monotonic()  # wall clock: the master's port timeout only
        for name, s in self.streams.items():
            self.gate.add_stream(name, s)
            s.arrived, s.since = now, self.time.master_newest  # silence counts from here on
        # the grid, for a monitor (and a lockstep rig, which waits at each T_k for the cycle's SYNC)
        self.event("cycling", first=self.gate.due, period=period)

    # -------------------------------------------------------------------------------------- reports
    def _drain(self, timeout: float) -> None:
        """Wait up to `timeout` for one report, then take every report already queued."""
        try:
            r = self.reports.get(timeout=timeout)
        except queue.Empty:
            return
        now = time.monotonic()  # wall clock: the master's port timeout only
        while True:
            self._handle(r, now)
            try:
                r = self.reports.get_nowait()
            except queue.Empty:
                return

    def _handle(self, r: Report, now: float) -> None:
        if isinstance(r, Crashed):
            raise ReaderCrashed(f"{r.stream}'s reader: {type(r.error).__name__}: {r.error}") from r.error
        s = self.streams[r.stream]
        if isinstance(r, Failed):
            s.errors += 1
            s.last_error = r.error
            return
        if not isinstance(r, Samples):
            return
        s.arrived = now
        s.late = False
        if s.lost:
            s.lost = False
            self.event("stream_back", stream=r.stream)
        for t_dev, sample in r.samples:
            t = self.time.to_master(r.stream, t_dev)
            if t is None:
                continue
            s.samples += 1
            s.newest = max(s.newest, t)
            heapq.heappush(self.pending, (t, ORDER[r.stream], next(self._seq), r.stream, sample))
            if self.gate is not None and r.stream == "kinect":
                # each frame's user for a monitor, as it comes (cycles use it later)
                self.telemetry.publish(BODY, t, body_message(sample, t))

    def _silent(self, name: str, s: Stream, now: float) -> float:
        """How long the stream has been silent: every stream but the master on the master's clock (so a
        run's outcome does not depend on how fast the host is), the master on the wall clock."""
        if name == MASTER:
            return now - s.arrived
        return self.time.master_newest - max(s.newest, s.since)

    def _check_lost(self, now: float) -> None:
        """Declare streams silent for timing.stream_timeout (the master: timing.master_timeout) lost. The
        cycles the lost stream held back are skipped, not run in a burst: a burst would send a volley of
        SYNCs and make the drives' heartbeat and feedback checks, which count core time and cycles, see
        a silence that was not there."""
        assert self.gate is not None
        timing = self.cfg.timing
        for name, s in self.streams.items():
            limit = timing.master_timeout if name == MASTER else timing.stream_timeout
            if not s.lost and (silent := self._silent(name, s, now)) > limit:
                s.lost = True  # the gate reads it: the stream holds no cycle back
                skipped = self.gate.due
                self._skip()
                self.event("stream_lost", stream=name, silent_s=silent, newest=s.newest,
                           skipped_cycles=round((self.gate.due - skipped) * self.desc.control.rate_hz))

    def _skip(self) -> None:
        """Skip the cycles wholly before the master's newest sample; the drives' checks follow the jump."""
        assert self.gate is not None and self.drives is not None
        self.gate.skip_to(self.time.master_newest)
        self.drives.skipped_to(self.gate.due)

    def _catch_up(self) -> None:
        """A core that has fallen more than timing.max_backlog behind its master's newest sample (a slow
        start, a stall of the host) skips the cycles in between instead of running them in a burst: a
        burst's SYNCs come faster than any drive can answer, and its feedback check would fail."""
        assert self.gate is not None
        behind = self.time.master_newest - self.gate.due
        if behind > self.cfg.timing.max_backlog:
            skipped = self.gate.due
            self._skip()
            self.event("behind", behind_s=behind,
                       skipped_cycles=round((self.gate.due - skipped) * self.desc.control.rate_hz))

    # ---------------------------------------------------------------------------------------- cycle
    def _release(self, until: float) -> None:
        """Give every sample stamped before `until` to its consumer, in timestamp order."""
        lt = self.latest
        while self.pending and self.pending[0][0] < until:
            t, _, _, stream, s = heapq.heappop(self.pending)
            if stream == "imu":
                imu: ImuSample = s
                assert imu.acc is not None and imu.gyr is not None
                self.fusion.add_imu(t, imu.acc, imu.gyr)
            elif stream == "encoders":
                enc: EncoderSample = s
                if all(enc.ok):
                    self.fusion.add_joints(t, enc.theta)
                else:
                    lt.incomplete_linkage += 1
                for _ in range(enc.start_presses):
                    self.rules.press_start()
                lt.trims += enc.trim_presses
                lt.encoders = enc
            elif stream == "kinect":
                lt.body, lt.body_t = s, t
            elif stream == "laser":
                lt.scan = s
                self.nav.add_scan(s)
            else:
                lt.fix = s
                self.nav.add_fix(t, s)

    def _skeleton(self, t: float, hand: Any) -> tuple[Skeleton | None, bool]:
        """The skeleton the cycle uses, and whether it is carried on the hand (core.skeleton_coast)."""
        b = self.latest.body
        hand_now = None if hand is None else _vec(hand)
        fresh = t - self.latest.body_t <= SKELETON_MAX_AGE
        if b is None or not b.tracked or not fresh:
            # carried only while the Kinect goes on sending frames without the user in them: frames that
            # stop (the device gone) leave nobody to carry
            carried = self.coast.carried(t, hand_now) if fresh else None
            return carried, carried is not None
        assert b.left_shoulder is not None and b.right_shoulder is not None and b.torso is not None
        skel = Skeleton(_vec(b.left_shoulder), _vec(b.right_shoulder), _vec(b.torso))
        self.coast.seen(self.latest.body_t, skel, hand_now)
        return skel, False

    @property
    def nav(self) -> Navigation:
        assert self.navigation is not None, "the navigation is made when the drives are opened"
        return self.navigation

    def _hold(self, out: Output, drives_ok: bool) -> str:
        """Why the robot must not move ("" if it may): a lost stream the mode needs, then the drives,
        then (lead mode) the outputs; the navigation adds its own (no_fix, blocked, done, stand)."""
        lost = [n for n in self.nav.needed if n in self.streams and self.streams[n].lost]
        if lost:
            return "stream_lost:" + ",".join(lost)
        if not drives_ok:
            return "drives_not_enabled"
        return out.reason.value if self.nav.mode == "lead" else ""

    def cycle(self) -> None:
        assert self.gate is not None and self.drives is not None
        cpu0 = time.thread_time()  # measurement only: CPU per cycle for the telemetry and the report
        for name in self.gate.late():  # going on without it (it may yet be declared lost)
            if not self.streams[name].late:
                self.streams[name].late = True
                self.event("stream_late", stream=name, newest=self.streams[name].newest, due=self.gate.due)
        t = self.t = self.gate.advance()
        self._release(t)
        est = self.fusion.estimate()
        hand = est.position if est is not None else None
        skel, carried = self._skeleton(t, hand)
        trims_ok = [self.rules.press_trim(hand, skel) for _ in range(self.latest.trims)]
        self.latest.trims = 0
        out = self.rules.compute(hand, skel)
        self.drives.await_feedback()  # the answers to the previous SYNC: the odometry's sample
        before = self.drives.status()
        nav = self.nav.step(t, before.left, before.right, out, self._hold(out, before.ok))
        cmd = Command(nav.v, nav.omega, nav.p_e, nav.h_e, nav.hold)
        status = self.drives.cycle(t, cmd.v, cmd.omega)
        if status.fault is not None:
            self.nav.halt()
        cpu = time.thread_time() - cpu0
        self.measured.record(cpu)
        snap = self._snapshot(hand, skel, carried, out, cmd, status, trims_ok, cpu)
        self.telemetry.publish(CYCLE, t, cycle_message(snap))

    def _snapshot(self, hand: Any, skel: Skeleton | None, carried: bool, out: Output, cmd: Command,
                  status: DriveStatus,
                  trims: list[bool], cpu: float) -> CycleSnapshot:
        """The cycle's telemetry's view of the app (core.app_report)."""
        ekf, lt = self.fusion.ekf, self.latest
        speeds = self.drives.geometry.wheel_speeds(cmd.v, cmd.omega) if self.drives else (0.0, 0.0)
        return CycleSnapshot(
            k=self.measured.cycles - 1, hand=hand, skeleton=skel, skeleton_carried=carried, out=out, cmd=cmd,
            status=status,
            trims=trims, cpu=cpu, ekf_x=ekf.x, ekf_p_diag=ekf.P.diagonal(), health=self.fusion.health,
            started=self.rules.started, wheel_speeds=speeds, body=lt.body, body_t=lt.body_t, fix=lt.fix,
            scan=lt.scan, incomplete_linkage=lt.incomplete_linkage, streams=self.streams,
            offsets=self.time.offsets, counters={n: self.readers[n].counters() for n in self.streams},
            telemetry_dropped=self.telemetry.dropped, navigation=self.nav.state())

    def run(self) -> None:
        """Cycles until `stop` is set. A cycle runs as soon as the gate allows; with every stream lost
        none runs, and after 2 x timing.master_timeout without a cycle the drives are quick-stopped."""
        if self.gate is None or self.drives is None:
            return  # stopped during start-up
        stop = self.stop
        last_cycle = time.monotonic()  # wall clock: the stall watchdog (no cycle at all) only
        while not stop.is_set():
            self._drain(0.01)
            now = time.monotonic()
            self._check_lost(now)
            self._catch_up()
            active = any(not s.lost for s in self.streams.values())
            while active and self.gate.ready() and not stop.is_set():
                self.cycle()
                last_cycle = now
                self.stalled = False
            # twice the stream timeout: a silent stream is declared lost first, which frees the gate
            if not self.stalled and now - last_cycle > 2.0 * self.cfg.timing.master_timeout:
                self.stalled = True
                self.drives.stop()
                self.nav.halt()
                self.event("stalled", silent_s=now - last_cycle, waiting_on=self.gate.waiting_on(),
                           complete={n: self.gate.complete_until(n) for n in self.streams},
                           due=self.gate.due)

    def shutdown(self) -> None:
        """Quick stop both drives (also after a failed start, which may have enabled one), stop the
        readers, close every device and port."""
        if self.drives is not None and self.drives_starting:
            # KeyError: the start failed before the RPDO was mapped, so the drive was never enabled
            with contextlib.suppress(KeyError):
                self.drives.stop()
            self.nav.halt()
            time.sleep(0.1)  # wall clock: let the drives' TPDOs show the state they reached
            self.event("stopped", drives=drive_state(self.drives.status()), **self.measured.summary())
        self.stop_readers.set()
        for r in self.readers.values():
            if r.is_alive():
                r.join(timeout=1.0)
            if r.close is not None and not r.is_alive():  # never close a device a thread still reads
                r.close()
        for close in reversed(self._closers):
            with contextlib.suppress(Exception):  # closing what failed must not hide the first error
                close()


__all__ = ["CoreApp", "StartupError"]
