"""The rig file (TOML): per device emulated or real, the world's options, the clock, the recorder.

Read through core.config.Section, so every error names the file and the dotted key, and unknown keys
are refused. hil/data/rig.toml is the all-emulated default.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from core.config import Section
from firmware_emulators.kinect import MODES as KINECT_MODES
from firmware_emulators.mti import MODELS
from hil.bus_listener import SHARED
from hil.delivery import LEAD
from hil.recorder import CHUNK_SIZE

DEFAULT_PATH = Path(__file__).parent / "data" / "rig.toml"
SERIAL_DEVICES = ("mti", "encoders", "laser", "stargazer")
DEVICES = (*SERIAL_DEVICES, "kinect", "drives")


@dataclass(frozen=True)
class DeviceSpec:
    """One device. Emulated: the rig makes its port; real: `where` is what the core opens (a serial path
    or pyserial URL, an OpenNI2 URI, python-can options), and the rig leaves the device alone."""

    name: str
    emulated: bool
    where: str | dict[str, Any] | None = None  # real devices only
    options: dict[str, Any] = field(default_factory=dict)  # emulated devices: model, transport, ...


@dataclass(frozen=True)
class RigSpec:
    file: str
    devices: dict[str, DeviceSpec]
    floor: str
    seed: int
    policy: str
    pace: float
    duration: float
    realtime: bool
    lead: float  # real time: s the loop runs ahead of the wall clock (a delivery worker writes on time)
    wait_for_core: bool
    core_timeout: float
    cycle_lag: float  # s after T_k at which a lockstep rig waits for the core's cycle k (see rig.toml)
    core: bool  # start the core's production entry point as its own process on the rig
    core_startup_timeout: float
    core_start_at: float  # world time at which the core's process starts (the devices power on at 0)
    out: Path
    chunk_size: int

    def emulated(self, name: str) -> bool:
        return self.devices[name].emulated


def _device(sec: Section, name: str) -> DeviceSpec:
    mode = sec.text("mode", choices=("emulated", "real"))
    spec: DeviceSpec
    if mode == "real":
        if name == "kinect":
            spec = DeviceSpec(name, False, sec.text("uri"))
        elif name == "drives":
            can = sec.table("can")
            options = {k: can.raw(k) for k in list(can.keys())}
            interface = can.text("interface")  # python-can needs at least the interface
            record = sec.flag("record", False)
            if record and interface not in SHARED:
                raise sec.error("record", f"a {interface} bus is the core's alone; only "
                                          f"{', '.join(SHARED)} buses can be listened to")
            spec = DeviceSpec(name, False, options, {"record": record})
        else:
            spec = DeviceSpec(name, False, sec.text("port"))
    elif name == "mti":
        spec = DeviceSpec(name, True, options={"model": sec.text("model", "mti-1g", choices=tuple(MODELS))})
    elif name == "laser":
        transport = sec.text("transport", "usb", choices=("usb", "ethernet"))
        spec = DeviceSpec(name, True, options={"transport": transport,
                                                "tcp_port": sec.integer("tcp_port", 0, min=0, max=65535)})
    elif name == "stargazer":
        # Decision: 0 by default. A missed CalcStop is answered by the driver's own wall-clock retry, and
        # while a host waits on the wall a lockstep rig cannot tell whether to run time: not reproducible.
        # The retry is tested in tests/test_stargazer.py (the driver against `lead-hil emulate stargazer`).
        spec = DeviceSpec(name, True, options={
            "missed_calc_stops": sec.integer("missed_calc_stops", 0, min=0, max=10)})
    elif name == "drives":
        spec = DeviceSpec(name, True, options={"bitrate": sec.integer("bitrate", 1_000_000, min=10_000,
                                                                       max=1_000_000)})
    elif name == "kinect":
        # the depth mode the core asks the emulator for (`mode` already says emulated or real)
        sizes = tuple(f"{m.width}x{m.height}" for m in KINECT_MODES)
        spec = DeviceSpec(name, True, options={"resolution": sec.text("resolution", "320x240",
                                                                        choices=sizes)})
    else:
        spec = DeviceSpec(name, True)
    sec.finish()
    return spec


def load(path: str | Path = DEFAULT_PATH, *, seed: int | None = None, duration: float | None = None,
         realtime: bool | None = None, out: str | Path | None = None, core: bool | None = None) -> RigSpec:
    """Read a rig file; the keyword arguments (the command line's) override the file's values."""
    top = Section.load(path)
    world, clock, rec, core_sec = (top.table(n) if top.has(n) else Section({}, top.file, n)  # defaults do
                               for n in ("world", "clock", "recorder", "core"))
    devs = top.table("devices")
    devices = {}
    for name in list(devs.keys()):
        if name not in DEVICES:
            raise devs.error(name, f"unknown device (known: {', '.join(DEVICES)})")
        devices[name] = _device(devs.table(name), name)
    for name in DEVICES:
        if name not in devices:
            raise devs.error(name, "missing (say mode = \"emulated\" or \"real\")")
    file_seed = world.integer("seed", 0, min=0)
    file_duration = world.number("duration", 10.0, min=0.0)
    file_realtime = clock.text("mode", "lockstep", choices=("lockstep", "realtime")) == "realtime"
    file_out = rec.text("out", "runs")
    file_core = core_sec.flag("run", False)
    run_core = file_core if core is None else core
    is_realtime = file_realtime if realtime is None else realtime
    spec = RigSpec(
        file=str(path), devices=devices,
        floor=world.text("floor", "flat", choices=("flat", "rough")),
        seed=file_seed if seed is None else seed,
        policy=world.text("policy", "goal", choices=("goal", "none")),
        pace=world.number("pace", 0.6, min=0.0, max=1.6),
        duration=file_duration if duration is None else duration,
        realtime=is_realtime,
        lead=clock.number("lead", LEAD, min=0.0, max=1.0),
        # with the core attached, a lockstep rig always waits for it: that is what makes runs reproducible
        wait_for_core=clock.flag("wait_for_core", False) or (run_core and not is_realtime),
        core_timeout=clock.number("core_timeout", 2.0, min=0.0),
        cycle_lag=clock.number("cycle_lag", 0.04, min=0.0, max=1.0),
        core=run_core,
        core_startup_timeout=core_sec.number("startup_timeout", 120.0, min=1.0),
        core_start_at=core_sec.number("start_at", 1.0, min=0.0),
        out=Path(file_out if out is None else out),
        chunk_size=rec.integer("chunk_size", CHUNK_SIZE, min=1024),
    )
    for sec in (world, clock, rec, core_sec, devs, top):
        sec.finish()
    return spec
