"""Hokuyo UTM-30LX driver: a SCIP 2.0 client that streams MD scans over USB (CDC-ACM) or TCP (-EW).

It configures the sensor as the SCIP manual says (stop any stream left running, read the PP
parameters, light the laser, MD over the configured window: the paper's -90..+90 deg) and takes time
from the sensor's 24-bit millisecond timer, unwrapped. Bad bytes are counted, never raised.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from core.config import Section
from core.description import RobotDescription
from core.description import load as load_description
from core.drivers.errors import DeviceError
from core.drivers.serialport import (
    MAX_REPLY_READS,
    SerialLike,
    baudrate_from,
    discard_input,
    open_port,
    read_ready,
    read_timeout_from,
)
from core.drivers.unwrap import Unwrap
from core.protocols import scip2
from core.protocols.scip2 import Command, Measure, Reply, Scan

DEFAULT_PATH = Path(str(resources.files("core") / "data" / "laser.toml"))
NO_OBJECT = 1  # the UTM-30LX's error value for "no object in range"; reported as inf
# Two scans more than this apart on the sensor's timer are not a gap in the stream but a jump of the
# timer (one bad stamp, or a reset): 40 scans in a row would have to be lost for a real gap this long.
TIME_JUMP_MS = 1000
GAP_MS = 60_000  # a confirmed forward jump up to this is a gap in the stream (its timer ran on), counted
PP_KEYS = ("DMIN", "DMAX", "ARES", "AMIN", "AMAX", "AFRT", "SCAN")  # the PP parameters the driver uses


class LaserError(DeviceError):
    """The sensor did not answer as SCIP 2.0 says it must."""


@dataclass(frozen=True)
class LaserScan:
    """One scan in the laser's frame: angle 0 straight ahead, counter-clockwise positive."""

    t: float  # sensor time (s) of step 0, from the unwrapped 24-bit ms timer
    angles: NDArray[np.float64]  # rad
    ranges: NDArray[np.float64]  # m; inf = no echo (nothing in range), nan = other error values
    timestamp_ms: int  # the raw 24-bit timer value


@dataclass(frozen=True)
class LaserConfig:
    port: str
    baudrate: int
    fov: tuple[float, float]  # rad, from the robot description
    cluster: int
    read_timeout: float  # s: bounds each port read so a silent sensor is noticed
    reply_reads: int  # reads to wait for a command's reply before giving up

    @classmethod
    def load(cls, path: str | Path = DEFAULT_PATH,
             description: RobotDescription | None = None) -> LaserConfig:
        return cls.from_section(Section.load(path), description or load_description())

    @classmethod
    def from_section(cls, sec: Section, desc: RobotDescription) -> LaserConfig:
        """The keys of laser.toml, from any table (the core's configuration has them under [laser])."""
        cfg = cls(port=sec.text("port"), baudrate=baudrate_from(sec, 115200),
                  fov=desc.laser_fov, cluster=sec.integer("cluster", 1, min=1, max=99),
                  read_timeout=read_timeout_from(sec, 0.01),
                  reply_reads=sec.integer("reply_reads", 200, min=1, max=MAX_REPLY_READS))
        sec.finish()
        return cfg


@dataclass
class LaserStats:
    scans: int = 0
    missed_scans: int = 0  # gaps in the sensor's timestamps
    time_jumps: int = 0  # scans dropped because their timer stamp jumped (see TIME_JUMP_MS)
    unexpected: int = 0  # replies nobody asked for, or with a status other than 99
    empty_reads: int = 0  # port reads that timed out with nothing (a silent sensor)
    stale_bytes: int = 0  # input discarded before start (what piled up while nobody read)


class HokuyoLaser:
    """SCIP 2.0 client over an opened byte link (pyserial port, or anything with read/write)."""

    READ_SIZE = 16384

    def __init__(self, link: SerialLike, fov: tuple[float, float] = (-math.pi / 2, math.pi / 2), *,
                 cluster: int = 1, reply_reads: int = 200) -> None:
        self.link = link
        self.fov = fov
        self.cluster = cluster
        self.reply_reads = reply_reads
        self.decoder = scip2.ReplyDecoder()
        self.stats = LaserStats()
        self.params: dict[str, int] = {}
        self.measure: Measure | None = None
        self._queue: list[Reply | Scan] = []
        self._clock = Unwrap(24, TIME_JUMP_MS, GAP_MS)  # the sensor's ms timer
        self._angles: tuple[Measure, NDArray[np.float64]] | None = None  # the last measure's, computed once

    @classmethod
    def from_config(cls, config: LaserConfig,
                    opener: Callable[..., SerialLike] = open_port) -> HokuyoLaser:
        link = opener(config.port, config.baudrate, key="laser.port", timeout=config.read_timeout)
        return cls(link, config.fov, cluster=config.cluster, reply_reads=config.reply_reads)

    # ------------------------------------------------------------ requests

    def _read(self) -> list[Reply | Scan]:
        try:
            data = read_ready(self.link, self.READ_SIZE)
        except OSError as exc:  # pyserial's SerialException too: the port went away
            raise LaserError(f"reading the laser's port failed: {exc}") from exc
        if not data:
            self.stats.empty_reads += 1
            return []
        return self.decoder.feed(data)

    def request(self, cmd: Command, ok: tuple[str, ...] = ("00",)) -> Reply:
        """Send `cmd` and wait (a bounded number of port reads) for its reply; scans meanwhile are kept."""
        self.link.write(cmd.encode())
        echo = cmd.echo.decode("latin-1")
        for _ in range(self.reply_reads):
            frames = self._read()
            for i, f in enumerate(frames):
                if isinstance(f, Reply) and f.echo == echo:
                    self._queue += frames[:i] + frames[i + 1:]
                    if f.status not in ok:
                        raise LaserError(f"{echo}: status {f.status} "
                                         f"({scip2.STATUS_NAMES.get(f.status, 'error')})")
                    return f
            self._queue += frames
        raise LaserError(f"{echo}: no reply after {self.reply_reads} reads")

    def start(self) -> Measure:
        """Put the sensor in a known state and start streaming MD over the configured window."""
        self.stats.stale_bytes += discard_input(self.link)  # a full buffer would swallow QT's reply
        self.request(Command("QT"))  # a stream left running by an earlier host stops here
        self._queue.clear()
        self.request(Command("SCIP2.0"), ok=("00", "0E"))  # 0E: already speaking SCIP 2.0
        pp = self.request(Command("PP")).info()
        try:
            self.params = {k: scip2.decimal(pp[k]) for k in PP_KEYS}
        except (KeyError, ValueError) as exc:
            raise LaserError(f"PP reply lacks a parameter or garbles one: {exc}: {pp}") from None
        p = self.params
        if p["ARES"] <= 0 or p["SCAN"] <= 0 or not p["AMIN"] <= p["AFRT"] <= p["AMAX"]:
            raise LaserError(f"PP parameters make no sense: {pp}")
        per_step = 2 * math.pi / p["ARES"]
        start = max(p["AMIN"], p["AFRT"] + math.ceil(self.fov[0] / per_step - 1e-9))
        end = min(p["AMAX"], p["AFRT"] + math.floor(self.fov[1] / per_step + 1e-9))
        self.request(Command("BM"), ok=("00", "02"))  # 02: the laser was already on
        self.measure = Measure("MD", start, end, self.cluster, 0, 0)
        self._clock.forget()  # a new stream: no gap to the last one
        self.request(self.measure.command_line())
        return self.measure

    def stop(self) -> None:
        self.request(Command("QT"))
        self.measure = None

    # ------------------------------------------------------------ streaming

    def poll(self) -> list[LaserScan]:
        """Read what has arrived (at most one port timeout) and return the whole scans in it."""
        frames, self._queue = [*self._queue, *self._read()], []
        out = []
        for f in frames:
            if isinstance(f, Scan) and f.status == "99" and self.measure is not None \
                    and f.measure.params()[:11] == self.measure.params()[:11]:
                scan = self._scan(f)
                if scan is not None:
                    out.append(scan)
            else:
                self.stats.unexpected += 1
        return out

    @property
    def period_ms(self) -> float:
        return 60000.0 / self.params["SCAN"]

    def _scan(self, f: Scan) -> LaserScan | None:
        period = self.period_ms * (f.measure.skip + 1)
        clock = self._clock(f.timestamp_ms, resume=round(period))
        if clock is None:
            self.stats.time_jumps += 1
            return None
        ms, gap = clock
        self.stats.missed_scans += max(0, round(gap / period) - 1)
        self.stats.scans += 1
        return LaserScan(t=ms / 1000.0, angles=self.angles(f.measure), ranges=self.ranges(f.values),
                         timestamp_ms=f.timestamp_ms)

    def angles(self, m: Measure) -> NDArray[np.float64]:
        """The centre angle of each value (a cluster's middle step). Shared by the scans of one MD: do not
        modify it."""
        if self._angles is not None and self._angles[0] == m:
            return self._angles[1]
        p = self.params
        first = m.start + (m.group - 1) / 2.0 - p["AFRT"]
        steps = first + m.group * np.arange(m.count, dtype=np.float64)
        angles = steps * (2 * math.pi / p["ARES"])
        angles.flags.writeable = False
        self._angles = (m, angles)
        return angles

    def ranges(self, values: NDArray[np.uint32]) -> NDArray[np.float64]:
        v = values.astype(np.float64)
        errors = v < self.params["DMIN"]
        return np.where(errors, np.where(v == NO_OBJECT, np.inf, np.nan), v / 1000.0)
