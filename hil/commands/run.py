"""`lead-hil run SCENARIO`: one run of the rig (world, emulated devices, CAN hub, recorder) with the core
as its own process on the rig's ports, to an MCAP file, then the scenario's verdict from the recording.
`--no-core`: the drives are driven by the scenario's scripted command instead (the rig alone, as a
producer of device data).

The run's duration: --duration, else the scenario's own, else the rig file's. The exit status says how
the run went (hil.run.exit_codes, docs/rig.md): a verdict that fails is 1; every way out leaves a
finished recording (or none, if nothing was recorded) and removes the run's temporary folder. The run
itself is hil.run.scenario_run's, which the pytest plugin shares."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from core.config import ConfigError
from hil import arguments, rigfile
from hil.run import exit_codes
from hil.run.outcome import fail
from hil.run.output import OutputExists, claim
from hil.run.scenario_run import load_spec, run_scenario
from hil.scenarios import SCENARIOS
from hil.scenarios.summary import summary


def register(sub: Any) -> None:
    p = sub.add_parser("run", help="run a scenario on the rig, record it to MCAP and give its verdict",
                       description=__doc__, epilog=exit_codes.EPILOG)
    p.add_argument("scenario", choices=sorted(SCENARIOS))
    p.add_argument("--seed", type=arguments.seed, default=None,
                   help="world and sensor noise seed (default: the rig file's)")
    p.add_argument("--duration", type=arguments.duration, default=None,
                   help="s of world time (default: the scenario's, else the rig file's)")
    p.add_argument("--realtime", action="store_true", default=None, help="pace by the wall clock")
    p.add_argument("--env", type=arguments.config_file, default=rigfile.DEFAULT_PATH,
                   help="rig file (TOML; default: all emulated, hil/data/rig.toml)")
    p.add_argument("--out", type=arguments.out_dir, default=None,
                   help="directory for the recording, DIR/SCENARIO-seedN.mcap (default: the rig file's)")
    p.add_argument("--fault", action="append", default=[], metavar="KIND@START[+DURATION][:KEY=VALUE,...]",
                   help="a fault, START s from the scenario's start (repeatable; `lead-hil list` names "
                        "the kinds; after the rig file's [[faults]])")
    p.add_argument("--force", action="store_true", help="overwrite the recording if it exists")
    p.add_argument("--no-core", action="store_true",
                   help="do not start the core: a scripted master drives the drives")
    p.add_argument("--start-streams", action="store_true",
                   help="with --no-core: start the laser, StarGazer and Kinect streams as their drivers "
                        "would")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    scenario = SCENARIOS[args.scenario]
    try:
        spec = load_spec(scenario, args.env, seed=args.seed, duration=args.duration, realtime=args.realtime,
                         out=args.out, core=False if args.no_core else None, faults=args.fault)
        mcap = claim(spec.out / f"{args.scenario}-seed{spec.seed}.mcap", args.force)
    except (ConfigError, OutputExists) as exc:
        fail("run", exc)
        return exit_codes.USAGE
    result = run_scenario(scenario, spec, mcap, streams=args.start_streams, progress=sys.stdout)
    if result.evaluation is not None:
        print(summary(result.evaluation), flush=True)
    return result.status
