"""Hagisonic StarGazer driver: sets the sensor up as its guide says, then turns each pose against a
ceiling landmark into the robot's position and heading h_c in the world frame, with the landmark map
from configuration (core/data/landmarks.toml).

The StarGazer sends no timestamps: its results (a pose or DeadZone) come every 100 ms while it
calculates, so the driver's clock is the count of results since CalcStart times 0.1 s.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from core.config import ConfigError, Section
from core.description import RobotDescription, wrap_pi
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
from core.protocols import stargazer as sg
from core.protocols.stargazer import Message, Pose

DATA = Path(str(resources.files("core") / "data"))
DEFAULT_PATH = DATA / "stargazer.toml"
RESULT_PERIOD = 0.1  # s: 10 results a second
MAP_SPAN = 1000.0  # m: a landmark map's coordinates, a building
CEILING = 20.0  # m: a landmark's height above the floor


class StarGazerError(DeviceError):
    """The sensor did not acknowledge what its guide says it acknowledges."""


@dataclass(frozen=True)
class Landmark:
    id: int
    x: float  # m, world frame
    y: float
    z: float  # m above the floor
    yaw: float  # rad: the landmark's x axis against the world's


@dataclass(frozen=True)
class LandmarkMap:
    landmarks: dict[int, Landmark]

    @classmethod
    def load(cls, path: str | Path = DATA / "landmarks.toml") -> LandmarkMap:
        top = Section.load(path)
        height = top.number("height", min=0.0, max=CEILING)
        marks: dict[int, Landmark] = {}
        for sec in top.tables("landmark"):
            ident = sec.integer("id", min=0, max=0xFFFF)  # the HLD1's IDs are under 4096
            if ident in marks:
                raise ConfigError(sec.file, sec.key("id"), f"landmark {ident} is listed twice")
            marks[ident] = Landmark(ident, sec.number("x", min=-MAP_SPAN, max=MAP_SPAN),
                                    sec.number("y", min=-MAP_SPAN, max=MAP_SPAN),
                                    sec.number("z", height, min=0.0, max=CEILING),
                                    math.radians(sec.number("yaw_deg", 0.0, min=-360.0, max=360.0)))
            sec.finish()
        top.finish()
        return cls(marks)


@dataclass(frozen=True)
class StarGazerFix:
    """The robot's pose in the world frame from one result."""

    t: float  # s since CalcStart, from the count of results
    x: float  # m
    y: float
    heading: float  # h_c, rad in (-pi, pi]
    landmark: int
    height: float  # m from the sensor up to the landmark


@dataclass(frozen=True)
class StarGazerConfig:
    port: str
    baudrate: int
    landmarks: LandmarkMap
    mount_xy: tuple[float, float]
    mark_type: str
    byte_gap: float
    calc_stop_tries: int
    read_timeout: float
    reply_reads: int

    @classmethod
    def load(cls, path: str | Path = DEFAULT_PATH,
             description: RobotDescription | None = None) -> StarGazerConfig:
        return cls.from_section(Section.load(path), description or load_description(), Path(path).parent)

    @classmethod
    def from_section(cls, sec: Section, desc: RobotDescription, maps: Path) -> StarGazerConfig:
        """The keys of stargazer.toml from any table; `map` (default landmarks.toml) is relative to `maps`."""
        map_path = maps / sec.text("map", "landmarks.toml")
        cfg = cls(port=sec.text("port"), baudrate=baudrate_from(sec, 115200),
                  landmarks=LandmarkMap.load(map_path),
                  mount_xy=(float(desc.stargazer.xyz[0]), float(desc.stargazer.xyz[1])),
                  mark_type=sec.text("mark_type", "HLD1L",
                                     choices=("HLD1S", "HLD1L", "HLD2S", "HLD2L", "HLD3S", "HLD3L")),
                  byte_gap=sec.number("byte_gap", 0.05, min=0.0, max=1.0),
                  calc_stop_tries=sec.integer("calc_stop_tries", 10, min=1, max=100),
                  read_timeout=read_timeout_from(sec, 0.05),
                  reply_reads=sec.integer("reply_reads", 100, min=1, max=MAX_REPLY_READS))
        sec.finish()
        return cfg


@dataclass
class StarGazerStats:
    results: int = 0
    dead_zone: int = 0  # results with no landmark in view
    unknown_landmark: int = 0  # poses against a landmark that is not in the map
    other: int = 0  # messages nobody asked for
    empty_reads: int = 0
    stale_bytes: int = 0  # input discarded before start (what piled up while nobody read)


class StarGazerDriver:
    READ_SIZE = 4096
    ACK_READS = 4  # reads to wait for CalcStop's acknowledgement before sending it again

    def __init__(self, link: SerialLike, landmarks: LandmarkMap,
                 mount_xy: tuple[float, float] = (0.0, 0.0), *, mark_type: str = "HLD1L",
                 byte_gap: float = 0.05, calc_stop_tries: int = 10, reply_reads: int = 100,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self.link = link
        self.landmarks = landmarks
        self.mount_xy = mount_xy
        self.mark_type = mark_type
        self.byte_gap = byte_gap
        self.calc_stop_tries = calc_stop_tries
        self.reply_reads = reply_reads
        self._sleep = sleep
        self.decoder = sg.StarGazerDecoder()
        self.stats = StarGazerStats()
        self._queue: list[Message | Pose] = []
        self._count = 0

    @classmethod
    def from_config(cls, config: StarGazerConfig,
                    opener: Callable[..., SerialLike] = open_port) -> StarGazerDriver:
        link = opener(config.port, config.baudrate, key="stargazer.port", timeout=config.read_timeout)
        return cls(link, config.landmarks, config.mount_xy, mark_type=config.mark_type,
                   byte_gap=config.byte_gap, calc_stop_tries=config.calc_stop_tries,
                   reply_reads=config.reply_reads)

    # ------------------------------------------------------------ commands

    def _send(self, data: bytes) -> None:
        for i in range(len(data)):  # the firmware loses bytes that come closer than 30-50 ms
            self.link.write(data[i:i + 1])
            if self.byte_gap:
                self._sleep(self.byte_gap)

    def _read(self) -> list[Message | Pose]:
        try:
            data = read_ready(self.link, self.READ_SIZE)
        except OSError as exc:  # pyserial's SerialException too: the port went away
            raise StarGazerError(f"reading the StarGazer's port failed: {exc}") from exc
        if not data:
            self.stats.empty_reads += 1
            return []
        return self.decoder.feed(data)

    def _await(self, want: Message, reads: int) -> bool:
        for _ in range(reads):
            frames = self._read()
            if want in frames:
                i = frames.index(want)
                self._queue += frames[:i] + frames[i + 1:]
                return True
            self._queue += frames
        return False

    def request(self, msg: Message) -> None:
        self._send(msg.encode())
        if not self._await(msg.ack(), self.reply_reads):
            raise StarGazerError(f"{msg.encode().decode()}: not acknowledged after {self.reply_reads} reads")

    def stop_calc(self) -> None:
        """CalcStop, repeated until acknowledged, as the guide requires."""
        stop = Message("#", "CalcStop")
        for _ in range(self.calc_stop_tries):
            self._send(stop.encode())
            if self._await(stop.ack(), self.ACK_READS):
                self._queue.clear()
                return
        raise StarGazerError(f"CalcStop: not acknowledged after {self.calc_stop_tries} tries")

    def start(self) -> None:
        """Stop, write the landmark type and Alone mode, commit with SetEnd, then CalcStart."""
        self.stats.stale_bytes += discard_input(self.link)  # a full buffer would swallow the replies
        self.stop_calc()
        self.request(Message("#", "MarkType", (self.mark_type,)))
        self.request(Message("#", "MarkMode", ("Alone",)))
        self.request(Message("#", "SetEnd"))
        if not self._await(sg.PARAMETER_UPDATE, self.reply_reads):
            raise StarGazerError(f"SetEnd: no ~!ParameterUpdate` after {self.reply_reads} reads")
        self._queue.clear()
        self.request(Message("#", "CalcStart"))
        self._count = 0

    # ------------------------------------------------------------ results

    def poll(self) -> list[StarGazerFix]:
        """Read what has arrived (at most one port timeout); return the fixes in it."""
        frames, self._queue = [*self._queue, *self._read()], []
        out = []
        for f in frames:
            if f == sg.DEAD_ZONE or (isinstance(f, Pose) and f.mode == "I"):
                self._count += 1
                self.stats.results += 1
                if isinstance(f, Pose):
                    fix = self.fix(f, self._count * RESULT_PERIOD)
                    if fix is not None:
                        out.append(fix)
                else:
                    self.stats.dead_zone += 1
            else:
                self.stats.other += 1
        return out

    def fix(self, pose: Pose, t: float) -> StarGazerFix | None:
        fix = locate(pose, t, self.landmarks, self.mount_xy)
        if fix is None:
            self.stats.unknown_landmark += 1
        return fix


def locate(pose: Pose, t: float, landmarks: LandmarkMap,
           mount_xy: tuple[float, float]) -> StarGazerFix | None:
    """The robot's pose in the world from the sensor's pose against a landmark of the map (None if the
    landmark is not in it). The sensor sits at `mount_xy` in the robot frame, facing forward."""
    lm = landmarks.landmarks.get(pose.marker_id)
    if lm is None:
        return None
    heading = wrap_pi(lm.yaw - math.radians(pose.angle_deg))  # the firmware's angle is negated
    c, s = math.cos(lm.yaw), math.sin(lm.yaw)
    lx, ly = pose.x_cm / 100.0, pose.y_cm / 100.0
    sx, sy = lm.x + c * lx - s * ly, lm.y + s * lx + c * ly
    ch, sh = math.cos(heading), math.sin(heading)
    mx, my = mount_xy
    x, y = sx - ch * mx + sh * my, sy - sh * mx - ch * my
    return StarGazerFix(t, x, y, heading, lm.id, pose.z_cm / 100.0)
