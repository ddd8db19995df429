"""The rig file (TOML): per device emulated or real, the world's options, the clock, the recorder.

Read through core.config.Section, so every error names the file and the dotted key, and unknown keys
are refused. hil/data/rig.toml is the all-emulated default.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from core.config import Section
from hil.arguments import DURATIONS, SEEDS, directory_problem
from hil.delivery.timing import LEAD
from hil.devices import DEVICES
from hil.devices.base import DeviceSpec
from hil.fault_kinds import KINDS
from hil.faults.fault import Fault, from_section
from hil.recording.writer import CHUNK_SIZE

DEFAULT_PATH = Path(__file__).parent / "data" / "rig.toml"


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
    # the core's timing.skeleton_coast (None: its own default); 0 is the paper's core (docs/safety.md)
    skeleton_coast: float | None
    out: Path
    chunk_size: int
    faults: tuple[Fault, ...] = ()  # the rig file's [[faults]], then the command line's --fault


    def emulated(self, name: str) -> bool:
        return self.devices[name].emulated


def _device(sec: Section, name: str) -> DeviceSpec:
    device = DEVICES[name]
    if sec.text("mode", choices=("emulated", "real")) == "real":
        spec = device.real(sec)
    else:
        spec = DeviceSpec(name, True, options=device.options(sec))
    sec.finish()
    return spec


def load(path: str | Path = DEFAULT_PATH, *, seed: int | None = None, duration: float | None = None,
         realtime: bool | None = None, out: str | Path | None = None, core: bool | None = None,
         faults: tuple[Fault, ...] = ()) -> RigSpec:
    """Read a rig file; the keyword arguments (the command line's) override the file's values, and its
    faults come after the file's."""
    top = Section.load(path)
    world, clock, rec, core_sec = (top.optional_table(n) for n in ("world", "clock", "recorder", "core"))
    devs = top.table("devices")
    devices = {}
    for name in list(devs.keys()):
        if name not in DEVICES:
            raise devs.error(name, f"unknown device (known: {', '.join(DEVICES)})")
        devices[name] = _device(devs.table(name), name)
    for name in DEVICES:
        if name not in devices:
            raise devs.error(name, "missing (say mode = \"emulated\" or \"real\")")
    file_seed = world.integer("seed", 0, min=SEEDS[0], max=SEEDS[1])
    file_duration = world.number("duration", 10.0, min=DURATIONS[0], max=DURATIONS[1])
    file_realtime = clock.text("mode", "lockstep", choices=("lockstep", "realtime")) == "realtime"
    file_out = rec.text("out", "runs")
    if out is None and (problem := directory_problem(Path(file_out))) is not None:
        raise rec.error("out", problem)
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
        core_timeout=clock.number("core_timeout", 2.0, min=0.0, max=600.0),
        cycle_lag=clock.number("cycle_lag", 0.04, min=0.0, max=1.0),
        core=run_core,
        # s: the core's own timing.startup_timeout range
        core_startup_timeout=core_sec.number("startup_timeout", 120.0, min=1.0, max=600.0),
        # s of world time the devices run before the core starts (the world is stepped until then)
        core_start_at=core_sec.number("start_at", 1.0, min=0.0, max=60.0),
        skeleton_coast=core_sec.number("skeleton_coast", min=0.0, max=10.0) if core_sec.has("skeleton_coast")
        else None,
        out=Path(file_out if out is None else out),
        chunk_size=rec.integer("chunk_size", CHUNK_SIZE, min=1024, max=64 << 20),  # bytes: in memory
        faults=(*(from_section(f, KINDS) for f in (top.tables("faults") if top.has("faults") else [])),
                *faults),
    )
    for sec in (world, clock, rec, core_sec, devs, top):
        sec.finish()
    return spec
