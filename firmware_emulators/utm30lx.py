"""Hokuyo UTM-30LX firmware: SCIP 2.0 over its USB (CDC-ACM) line or the -EW's TCP port.

Truth is the true range of each of the 1081 steps (metres, inf = nothing within range), step 0 at
-135 deg, counter-clockwise. The emulator adds the accuracy model, mm quantisation, the range limits and
error values, and stamps each scan with its 24-bit millisecond timer at step 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from core.protocols import scip2
from core.protocols.scip2 import Command, Measure, ScipStatus
from core.protocols.stream import DecodeStats
from firmware_emulators.rx_timeout import TimedReceiver
from firmware_emulators.serial_device import Emission

# Error values (table 4 of C-42-03320B, UTM-30LX): what is sent instead of a distance.
NO_OBJECT = 1  # nothing in range, no echo
TOO_NEAR = 4  # object out of range at the near end


@dataclass(frozen=True)
class Utm30lxSpec:
    """PP values of the UTM-30LX, and its accuracy (+-30 mm to 10 m, +-50 mm beyond)."""

    model: str = "UTM-30LX"
    dmin: int = 23  # mm
    dmax: int = 60000  # mm
    ares: int = 1440  # steps per turn
    amin: int = 0
    amax: int = 1080
    afrt: int = 540  # the step straight ahead
    rpm: int = 2400
    # Decision: the datasheet's +-30 / +-50 mm are taken as 3 sigma bounds of a gaussian, clipped there.
    tolerance_near: float = 0.030
    tolerance_far: float = 0.050
    near_limit: float = 10.0

    @property
    def period(self) -> float:
        return 60.0 / self.rpm

    @property
    def steps(self) -> int:
        return self.amax - self.amin + 1

    def pp(self) -> list[tuple[str, str]]:
        return [("MODL", self.model), ("DMIN", str(self.dmin)), ("DMAX", str(self.dmax)),
                ("ARES", str(self.ares)), ("AMIN", str(self.amin)), ("AMAX", str(self.amax)),
                ("AFRT", str(self.afrt)), ("SCAN", str(self.rpm))]


UTM_30LX = Utm30lxSpec()


@dataclass
class _Job:
    """An MD/MS stream or a pending GD/GS: which scan comes next and how many are still to send."""

    measure: Measure
    tag: str
    next_scan: int  # index k of the next scan to send (scan k starts at k * period)
    left: int | None  # scans still to send, None = until QT


class Utm30lx:
    """Stepped UTM-30LX. Scans start every 25 ms from power-on (t = 0); data leaves the sensor when the
    last requested step has been measured."""

    baudrate = 115200  # nominal: the USB CDC-ACM line and TCP ignore it

    def __init__(self, spec: Utm30lxSpec = UTM_30LX, *, seed: int = 0, noise: bool = True) -> None:
        self.spec = spec
        self.noise = noise
        self._rng = np.random.default_rng(seed)
        self._truth: NDArray[np.float64] = np.full(spec.steps, np.inf)
        self._commands = TimedReceiver(scip2.CommandDecoder())
        self._laser = False
        self._time_adjust = False
        self._timer_zero = 0.0
        self._jobs: list[_Job] = []
        self.scans_sent = 0

    @property
    def command_stats(self) -> DecodeStats:
        return self._commands.stats

    def set_truth(self, truth: NDArray[np.float64]) -> None:
        r = np.asarray(truth, dtype=np.float64)
        if r.shape != (self.spec.steps,):
            raise ValueError(f"truth must be {self.spec.steps} ranges, got shape {r.shape}")
        self._truth = r

    # ------------------------------------------------------------ clock

    def _scan_index_after(self, t: float) -> int:
        """The first scan starting at or after t."""
        return int(np.ceil(t / self.spec.period - 1e-9))

    def _emit_time(self, job: _Job) -> float:
        return (job.next_scan + (job.measure.end + 1) / self.spec.ares) * self.spec.period

    def next_event(self) -> float | None:
        return min((self._emit_time(j) for j in self._jobs), default=None)

    def _timestamp(self, t: float) -> int:
        return round((t - self._timer_zero) * 1000.0) % scip2.TIMESTAMP_MODULUS

    # ------------------------------------------------------------ measurement

    def measure(self, m: Measure) -> NDArray[np.int64]:
        """What the sensor reports for steps m.start..m.end now: distances in mm or error values."""
        s = self.spec
        r = self._truth[m.start - s.amin:m.end - s.amin + 1]
        finite = np.isfinite(r)
        rr = np.where(finite, r, 0.0)
        if self.noise:
            tol = np.where(rr <= s.near_limit, s.tolerance_near, s.tolerance_far)
            rr = rr + np.clip(self._rng.normal(0.0, 1.0, r.shape) * tol / 3.0, -tol, tol)
        # The detection window applies to the true range; a noisy reading inside it stays inside it.
        mm = np.clip(np.rint(rr * 1000.0), s.dmin, s.dmax)
        true_mm = np.where(finite, r, np.inf) * 1000.0
        out = np.where(true_mm > s.dmax, NO_OBJECT, np.where(true_mm < s.dmin, TOO_NEAR, mm)).astype(np.int64)
        if m.group > 1:  # the nearest valid distance of each group, else the group's first error value
            pad = (-len(out)) % m.group
            groups = np.concatenate([out, np.full(pad, NO_OBJECT)]).reshape(-1, m.group)
            valid = np.where(groups >= s.dmin, groups, np.iinfo(np.int64).max)
            best = valid.min(axis=1)
            out = np.where(best == np.iinfo(np.int64).max, groups[:, 0], best)
        if m.nchars == 2:  # Decision (unverified): 2-character data saturates at 4095 mm
            out = np.minimum(out, 4095)
        return out

    # ------------------------------------------------------------ the device

    def step(self, t: float, rx: bytes) -> list[Emission]:
        out = self._due_scans(t)
        for cmd in self._commands.feed(t, rx):
            answer = self._answer(cmd, t)
            if answer:
                out.append(Emission(t, answer))
        return out

    def _due_scans(self, t: float) -> list[Emission]:
        out: list[Emission] = []
        while self._jobs:
            job = min(self._jobs, key=self._emit_time)
            te = self._emit_time(job)
            if te > t:
                break
            out.append(Emission(te, self._scan_message(job)))
        return out

    def _scan_message(self, job: _Job) -> bytes:
        m = job.measure
        stamp = self._timestamp(job.next_scan * self.spec.period)
        job.next_scan += m.skip + 1
        self.scans_sent += 1
        if job.left is not None:
            job.left -= 1
        if m.streaming:
            echo = Command(m.command, m.params(scans=job.left or 0), job.tag).echo
            status = "99"
        else:
            echo = Command(m.command, m.params(), job.tag).echo
            status = "00"
        data = scip2.encode_scan(echo, status, stamp, self.measure(m), m.nchars)
        if job.left == 0:
            if job in self._jobs:
                self._jobs.remove(job)
            if m.streaming:  # the manual: the laser goes off once the requested scans are sent
                self._laser = False
        return data

    def _answer(self, cmd: Command, t: float) -> bytes:
        echo = cmd.echo
        name = cmd.name
        if name in scip2.MEASURE_COMMANDS:
            return self._measure_command(cmd, t)
        if name == "BM":
            if self._time_adjust:
                return scip2.encode_reply(echo, "10")
            status = "02" if self._laser else "00"
            self._laser = True
            return scip2.encode_reply(echo, status)
        if name == "QT":
            self._jobs.clear()
            self._laser = False
            return scip2.encode_reply(echo, "00")
        if name in ("RS", "RT"):
            self._jobs.clear()
            self._laser = False
            self._time_adjust = False
            self._timer_zero = t
            return scip2.encode_reply(echo, "00")
        if name == "TM":
            return self._time_sync(cmd, t)
        if name == "VV":
            return scip2.encode_info(echo, [
                ("VEND", "Hokuyo Automatic Co.,Ltd."), ("PROD", f"SOKUIKI Sensor TOP-URG {self.spec.model}"),
                ("FIRM", "1.1.3 (lead-hil emulator)"), ("PROT", "SCIP 2.0"), ("SERI", "H0000000")])
        if name == "PP":
            return scip2.encode_info(echo, self.spec.pp())
        if name == "II":
            return scip2.encode_info(echo, [
                ("MODL", self.spec.model), ("LASR", "ON" if self._laser else "OFF"),
                ("SCSP", f"Initial({self.spec.rpm}[rpm])"), ("MESM", "Measuring by Normal Mode"),
                ("SBPS", "Full Speed USB"), ("TIME", f"{self._timestamp(t):06X}"),
                ("STAT", "Stable 000 no error.")])
        if name == "%ST":  # laser state, read by some hosts (hokuyolx) before anything else
            state = "002" if self._time_adjust else "004" if self._jobs else "003" if self._laser else "000"
            return scip2.encode_reply(echo, "00", [state.encode()])
        # SCIP2.0 on a sensor already speaking SCIP 2.0 is, like any unknown command, "0E".
        return scip2.encode_reply(echo, "0E")

    def _measure_command(self, cmd: Command, t: float) -> bytes:
        try:
            m = scip2.parse_measure(cmd, self.spec.amin, self.spec.amax)
        except ScipStatus as exc:
            return scip2.encode_reply(cmd.echo, exc.status)
        if self._time_adjust:
            return scip2.encode_reply(cmd.echo, "10")
        first = self._scan_index_after(t)
        if m.streaming:
            self._jobs = [j for j in self._jobs if not j.measure.streaming]
            self._laser = True  # MD lights the laser itself
            self._jobs.append(_Job(m, cmd.tag, first, m.scans or None))
            return scip2.encode_reply(cmd.echo, "00")
        if not self._laser:
            return scip2.encode_reply(cmd.echo, "10")
        # GD/GS: the latest measurement, i.e. the last scan whose requested steps are all measured
        job = _Job(m, cmd.tag, first, 1)
        latest = math.floor(t / self.spec.period - (m.end + 1) / self.spec.ares + 1e-9)
        if latest >= 0:
            job.next_scan = latest
            return self._scan_message(job)
        self._jobs.append(job)  # none yet since power-on: the first one
        return b""

    def _time_sync(self, cmd: Command, t: float) -> bytes:
        echo = cmd.echo
        code = cmd.params
        if code == "0":
            if self._time_adjust:
                return scip2.encode_reply(echo, "02")
            self._time_adjust = True
            self._jobs.clear()
            self._laser = False
            return scip2.encode_reply(echo, "00")
        if code == "1":
            if not self._time_adjust:
                return scip2.encode_reply(echo, "04")
            return scip2.encode_reply(echo, "00", [scip2.encode_int(self._timestamp(t), 4)])
        if code == "2":
            if not self._time_adjust:
                return scip2.encode_reply(echo, "03")
            self._time_adjust = False
            return scip2.encode_reply(echo, "00")
        return scip2.encode_reply(echo, "01")
