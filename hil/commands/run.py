"""`lead-hil run SCENARIO`: one run of the rig (world, emulated devices, CAN hub, recorder) with the core
as its own process on the rig's ports, to an MCAP file. `--no-core`: the drives are driven by the
scenario's scripted command instead (the rig alone, as a producer of device data)."""

from __future__ import annotations

import argparse
import signal
import sys
import tempfile
from pathlib import Path
from typing import Any

from core.config import ConfigError
from hil import arguments, rigfile
from hil.core_config import core_env, write_core_config
from hil.core_process import CoreProcess
from hil.devices import start_streams
from hil.rig import Rig, Scenario
from hil.scenarios import walk
from hil.startup import StartUpError

SCENARIOS: dict[str, Scenario] = {"walk": walk.SCENARIO}


def register(sub: Any) -> None:
    p = sub.add_parser("run", help="run a scenario on the rig and record it to MCAP")
    p.add_argument("scenario", choices=sorted(SCENARIOS))
    p.add_argument("--seed", type=arguments.seed, default=None,
                   help="world and sensor noise seed (default: the rig file's)")
    p.add_argument("--duration", type=arguments.duration, default=None,
                   help="s of world time (default: the rig file's)")
    p.add_argument("--realtime", action="store_true", default=None, help="pace by the wall clock")
    p.add_argument("--env", type=arguments.config_file, default=rigfile.DEFAULT_PATH,
                   help="rig file (TOML; default: all emulated, hil/data/rig.toml)")
    p.add_argument("--out", type=arguments.out_dir, default=None,
                   help="directory for the recording (default: the rig file's)")
    p.add_argument("--no-core", action="store_true",
                   help="do not start the core: a scripted master drives the drives")
    p.add_argument("--start-streams", action="store_true",
                   help="with --no-core: start the laser, StarGazer and Kinect streams as their drivers "
                        "would")
    p.set_defaults(func=run)


def _name(out: Path, scenario: str, seed: int) -> Path:
    n = 0
    while (path := out / f"{scenario}-seed{seed}{f'-{n}' if n else ''}.mcap").exists():
        n += 1
    return path


def run(args: argparse.Namespace) -> int:
    try:
        spec = rigfile.load(args.env, seed=args.seed, duration=args.duration, realtime=args.realtime,
                            out=args.out, core=False if args.no_core else None)
    except ConfigError as exc:
        print(f"lead-hil run: {exc}", file=sys.stderr)
        return 2
    mcap = _name(spec.out, args.scenario, spec.seed)
    with tempfile.TemporaryDirectory(prefix="lead-hil-rig-") as work, \
            Rig(spec, SCENARIOS[args.scenario], Path(work), mcap) as rig:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: setattr(rig, "stopping", True))
        core_toml = write_core_config(rig, mcap.with_suffix(".core.toml"))
        for name, where in rig.ports().items():
            print(f"{name}: {where}", flush=True)
        if spec.core:
            log = mcap.with_suffix(".core.log")
            env = core_env(rig)
            rig.attach_core(lambda: CoreProcess(core_toml, log, env))
            print(f"core: python -m core --config {core_toml} (output in {log})", flush=True)
        hosts = start_streams(rig.ports()) if args.start_streams and not spec.core else None
        try:
            report = rig.run()
        except StartUpError as exc:
            print(f"lead-hil run: {exc}", file=sys.stderr)
            return 1
        if hosts is not None:
            hosts.close()
    print(f"wrote {mcap} ({mcap.stat().st_size} bytes, {report.duration:.2f} s of world time, "
          f"{'real time' if spec.realtime else 'lockstep'})")
    print(f"wrote {core_toml} (the core's configuration for these ports)")
    print("device bytes: " + ", ".join(f"{k} {v}" for k, v in report.bytes_out.items()))
    if rig.startup is not None:
        r = rig.startup.report
        print(f"core start-up: {r.wall:.1f} s, cycling from T_0 = {r.first_cycle:.3f} s of world time")
    if rig.core_exit is not None:
        print(f"core: exit status {rig.core_exit}")
    if report.core_timeouts:
        print(f"the core did not answer {len(report.core_timeouts)} of {report.cycles_waited} cycles in time")
    return 0
