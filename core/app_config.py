"""The core's configuration file (TOML; docs/core-app.md, example core/data/core.example.toml).

The same schema on the robot and in the harness (the rig writes it): ports by path or pyserial URL, the
Kinect's OpenNI2 URI, python-can options, the robot description. Every error names the file and the
dotted key; unknown keys are rejected. A device table that is absent is a device the robot lacks; the
encoder board (the time base) and the drives are required. The [drives] table is checked when the bus
is opened (DifferentialDrives.from_config), before any other device is touched.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from core import description, eds_file
from core.config import Section
from core.controller import Gains
from core.description import RobotDescription
from core.drivers import serialport
from core.drivers.hokuyo import LaserConfig
from core.drivers.kinect import KinectConfig
from core.drivers.stargazer import DATA, StarGazerConfig
from core.navigation import MODES
from core.navigation_config import NavigationConfig
from core.protocols import encoder_board as eb
from core.waypoints import WaypointParams, points

IMU_MODELS = ("mti-1g", "mti-300")  # first generation (legacy MTData) or 4th generation (MTData2)
ENCODER_MODELS = ("mae2-board-v1",)  # docs/protocols/encoder-board.md, protocol version 1
LASER_MODELS = ("utm-30lx",)
STARGAZER_MODELS = ("hld1",)  # the 1-ID firmware's I results


@dataclass(frozen=True)
class SerialDevice:
    model: str
    port: str  # device path or pyserial URL
    baudrate: int
    read_timeout: float  # s, each port read: bounds how long a reader waits on a silent device


@dataclass(frozen=True)
class Timing:
    stream_timeout: float  # s of master (encoder board) time without a sample before a stream is lost
    master_timeout: float  # s of wall clock without a sample from the master itself (a port timeout)
    max_backlog: float  # s the next cycle may lag the master's newest sample before cycles are skipped
    stream_wait: float  # s of master time past T_k after which a late stream no longer holds cycle k back
    skeleton_coast: float  # s a lost skeleton is carried on the hand (core.skeleton_coast); 0: not at all
    startup_timeout: float  # s of wall clock to wait for the encoder board's first sample


@dataclass(frozen=True)
class Telemetry:
    socket: str | None  # Unix datagram socket a monitor has bound; JSON lines are sent there
    mcap: str | None  # the core's own MCAP log


@dataclass(frozen=True)
class CoreConfig:
    file: str
    description: RobotDescription
    imu: SerialDevice | None
    encoders: SerialDevice
    laser: tuple[SerialDevice, LaserConfig] | None
    stargazer: tuple[SerialDevice, StarGazerConfig] | None
    kinect: KinectConfig | None
    drives: Section  # read by DifferentialDrives.from_config when the bus is opened
    gains: Gains
    timing: Timing
    telemetry: Telemetry
    mode: str  # [navigation] mode: "lead" (test 3), "waypoints" (test 2) or "stand" (test 1)
    navigation: NavigationConfig  # the description's VFH+, localisation and following parameters
    course: WaypointParams | None  # the waypoints and laps (mode "waypoints" only)


def _serial(sec: Section, models: tuple[str, ...], baudrate: int, read_timeout: float) -> SerialDevice:
    return SerialDevice(sec.text("model", choices=models), sec.text("port"),
                        serialport.baudrate_from(sec, baudrate),
                        serialport.read_timeout_from(sec, read_timeout))


def _path(sec: Section, name: str, base: Path) -> str | None:
    value = sec.text(name, "")
    return str(base / value) if value else None


def load(path: str | Path) -> CoreConfig:
    """Read and check a core configuration; raises core.config.ConfigError naming file and key."""
    top = Section.load(path)
    base = Path(top.file).parent
    desc_key = top.text("description", "default")
    desc = description.load(description.DEFAULT_PATH if desc_key == "default" else base / desc_key)

    imu = None
    if top.has("imu"):
        s = top.table("imu")
        imu = _serial(s, IMU_MODELS, 115200, 0.05)
        s.finish()
    s = top.table("encoders")
    encoders = _serial(s, ENCODER_MODELS, eb.BAUDRATE, 0.05)
    s.finish()
    laser = None
    if top.has("laser"):
        s = top.table("laser")
        model = s.text("model", choices=LASER_MODELS)
        lc = LaserConfig.from_section(s, desc)
        laser = (SerialDevice(model, lc.port, lc.baudrate, lc.read_timeout), lc)
    stargazer = None
    if top.has("stargazer"):
        s = top.table("stargazer")
        model = s.text("model", choices=STARGAZER_MODELS)
        sc = StarGazerConfig.from_section(s, desc, base if s.has("map") else DATA)
        stargazer = (SerialDevice(model, sc.port, sc.baudrate, sc.read_timeout), sc)
    kinect = KinectConfig.from_section(top.table("kinect")) if top.has("kinect") else None
    drives = top.table("drives")
    eds_file.checked_path(drives, "eds")  # read again by DifferentialDrives.from_config

    s = top.optional_table("controller")
    # 1/s: ten times the defaults; beyond, any error saturates the limits within a cycle
    gains = Gains(s.number("speed_gain", 1.0, min=0.0, max=10.0),
                  s.number("turn_gain", 1.5, min=0.0, max=15.0))
    s.finish()
    s = top.optional_table("timing")
    timing = Timing(s.number("stream_timeout", 0.5, min=0.01, max=60.0),
                    s.number("master_timeout", 0.5, min=0.01, max=600.0),
                    s.number("max_backlog", 0.1, min=0.02, max=10.0),
                    # s: more than a lockstep rig's cycle_lag (0.04 s; hil/data/rig.toml), so that a stream is
                    # late only when it is silent, and less than max_backlog, which would skip the cycle first
                    s.number("stream_wait", 0.06, min=0.005, max=10.0),
                    # s; 0 (the default) is the paper's core, which stops whenever the Kinect loses the user.
                    # Off by default: a carried skeleton keeps its heights, so a user who bends meanwhile
                    # is not gated by theta_V (docs/safety.md, "The paper's own failure")
                    s.number("skeleton_coast", 0.0, min=0.0, max=10.0),
                    s.number("startup_timeout", 10.0, min=0.1, max=600.0))
    if timing.stream_wait >= timing.max_backlog:
        raise s.error("stream_wait", f"{timing.stream_wait} s must be less than timing.max_backlog "
                                     f"({timing.max_backlog} s): the late cycle would be skipped instead")
    s.finish()
    s = top.optional_table("navigation")
    mode = s.text("mode", "lead", choices=MODES)
    navigation = NavigationConfig.from_description(desc)
    course = None
    if mode == "waypoints":
        course = WaypointParams.course(points(s, "waypoints"), s.integer("laps", 1, min=1, max=1000),
                                       navigation.following)
    else:  # a course the mode never drives is a mistake, not a default
        for key in ("waypoints", "laps"):
            if s.has(key):
                raise s.error(key, f'only for mode = "waypoints" (mode is "{mode}")')
    s.finish()
    telemetry = Telemetry(None, None)
    if top.has("telemetry"):
        s = top.table("telemetry")
        telemetry = Telemetry(_path(s, "socket", base), _path(s, "mcap", base))
        s.finish()
    top.finish()
    return CoreConfig(top.file, desc, imu, encoders, laser, stargazer, kinect, drives, gains, timing,
                      telemetry, mode, navigation, course)
