"""`lead-hil run SCENARIO`: one run of the rig (world, emulated devices, CAN hub, recorder) with the core
as its own process on the rig's ports, to an MCAP file. `--no-core`: the drives are driven by the
scenario's scripted command instead (the rig alone, as a producer of device data).

The exit status says how the run went (hil.run.exit_codes, docs/rig.md); every way out leaves a finished
recording (or none, if nothing was recorded) and removes the run's temporary folder."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from core.config import ConfigError
from hil import arguments, rigfile
from hil.core_config import core_env, write_core_config
from hil.coreside.process import CoreProcess
from hil.coreside.startup import StartUpError
from hil.devices import start_streams
from hil.peer_died import how_it_ended
from hil.rig import Rig, RunReport
from hil.run import exit_codes
from hil.run.folder import run_folder
from hil.run.interrupts import Interrupts
from hil.run.outcome import fail, guarded, start_failed
from hil.run.output import OutputExists, claim
from hil.scenarios import SCENARIOS


def register(sub: Any) -> None:
    p = sub.add_parser("run", help="run a scenario on the rig and record it to MCAP",
                       description=__doc__, epilog=exit_codes.EPILOG)
    p.add_argument("scenario", choices=sorted(SCENARIOS))
    p.add_argument("--seed", type=arguments.seed, default=None,
                   help="world and sensor noise seed (default: the rig file's)")
    p.add_argument("--duration", type=arguments.duration, default=None,
                   help="s of world time (default: the rig file's)")
    p.add_argument("--realtime", action="store_true", default=None, help="pace by the wall clock")
    p.add_argument("--env", type=arguments.config_file, default=rigfile.DEFAULT_PATH,
                   help="rig file (TOML; default: all emulated, hil/data/rig.toml)")
    p.add_argument("--out", type=arguments.out_dir, default=None,
                   help="directory for the recording, DIR/SCENARIO-seedN.mcap (default: the rig file's)")
    p.add_argument("--force", action="store_true", help="overwrite the recording if it exists")
    p.add_argument("--no-core", action="store_true",
                   help="do not start the core: a scripted master drives the drives")
    p.add_argument("--start-streams", action="store_true",
                   help="with --no-core: start the laser, StarGazer and Kinect streams as their drivers "
                        "would")
    p.set_defaults(func=run)


def _fail(message: object) -> None:
    fail("run", message)


def run(args: argparse.Namespace) -> int:
    try:
        spec = rigfile.load(args.env, seed=args.seed, duration=args.duration, realtime=args.realtime,
                            out=args.out, core=False if args.no_core else None)
        mcap = claim(spec.out / f"{args.scenario}-seed{spec.seed}.mcap", args.force)
    except (ConfigError, OutputExists) as exc:
        _fail(exc)
        return exit_codes.USAGE
    return guarded("run", mcap, lambda interrupts: _run(args, spec, mcap, interrupts))


def _run(args: argparse.Namespace, spec: rigfile.RigSpec, mcap: Path, interrupts: Interrupts) -> int:
    with run_folder("rig") as work, Rig(spec, SCENARIOS[args.scenario], Path(work), mcap) as rig:
        interrupts.arm(rig)
        rig.watch.say = lambda line: print(line, flush=True)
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
            _fail(exc)
            _fail(f"the recording up to here is {mcap}")
            return start_failed(rig)
        finally:
            interrupts.settle()
            if hosts is not None:
                hosts.close()
    return _summary(rig, report, mcap, core_toml, interrupts.signum)


def _summary(rig: Rig, report: RunReport, mcap: Path, core_toml: Path, signum: int | None) -> int:
    spec = rig.spec
    print(f"wrote {mcap} ({mcap.stat().st_size} bytes, {report.duration:.2f} s of world time, "
          f"{'real time' if spec.realtime else 'lockstep'})")
    print(f"wrote {core_toml} (the core's configuration for these ports)")
    print("device bytes: " + ", ".join(f"{k} {v}" for k, v in report.bytes_out.items()))
    if spec.realtime:
        print(f"real time: the loop fell at most {report.max_lateness * 1e3:.1f} ms behind the wall clock "
              f"(at {report.max_lateness_at:.2f} s)")
    if rig.startup is not None:
        r = rig.startup.report
        print(f"core start-up: {r.wall:.1f} s, cycling from T_0 = {r.first_cycle:.3f} s of world time")
    if rig.core_exit is not None:
        print(f"core: {how_it_ended(rig.core_exit)}")
    if signum is not None:
        _fail(f"interrupted at {report.duration:.2f} s of world time; the recording is finished")
        return exit_codes.interrupted(signum)
    if report.core_timeouts:
        _fail(f"the core did not answer {len(report.core_timeouts)} of {report.cycles_waited} cycles in time")
        return exit_codes.FAILED
    if rig.core_exit not in (None, 0):
        _fail(f"the core did not stop cleanly ({how_it_ended(rig.core_exit)}; its log: "
              f"{mcap.with_suffix('.core.log')})")
        return exit_codes.FAILED
    return exit_codes.OK
