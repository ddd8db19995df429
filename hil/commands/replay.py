"""`lead-hil replay RECORDING`: the recording's device side played back to a fresh core process in
lockstep (hil.replay), recorded again, and the core's outputs compared with the recorded ones.
Exit status 0 if they agree, 1 at the first divergence (printed), 2 for an unusable recording."""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Any

from core.config import ConfigError
from hil import recording, rigfile
from hil.core_config import core_env, write_core_config
from hil.core_process import CoreProcess
from hil.replay import ReplayRig, compare
from hil.startup import StartUpError


def register(sub: Any) -> None:
    p = sub.add_parser("replay", help="replay a recording's device bytes into a fresh core and compare")
    p.add_argument("recording", type=Path, help="an MCAP file written by `lead-hil run` (lockstep)")
    p.add_argument("--env", type=Path, default=rigfile.DEFAULT_PATH, help="rig file (its clock and core)")
    p.add_argument("--out", type=Path, default=None, help="directory for the replay's recording")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        rec = recording.read(args.recording)
    except (OSError, ValueError) as exc:
        print(f"lead-hil replay: {args.recording}: {exc}", file=sys.stderr)
        return 2
    if not rec.cycles:
        print(f"lead-hil replay: {args.recording}: no /core/cycle telemetry: not a run with the core",
              file=sys.stderr)
        return 2
    try:
        spec = rigfile.load(args.env, realtime=False, core=True)
    except ConfigError as exc:
        print(f"lead-hil replay: {exc}", file=sys.stderr)
        return 2
    if rec.core_wait is None or rec.cycling is None:
        print(f"lead-hil replay: {args.recording}: no /rig/core_wait or `cycling` event: not a lockstep "
              "run with the core", file=sys.stderr)
        return 2
    out = args.out or args.recording.parent
    mcap = out / f"{args.recording.stem}-replay.mcap"
    # the recorded run ended at the boundary of the last cycle its rig waited for (hil.rig): the replay
    # waits for as many (the telemetry also has the cycles the core ran ahead, which nobody waited for)
    duration = (rec.core_wait["cycles"] - 1) * rec.cycling["period"] + spec.cycle_lag
    with tempfile.TemporaryDirectory(prefix="lead-hil-replay-") as work, \
            ReplayRig(spec, rec, Path(work), mcap) as rig:
        core_toml = write_core_config(rig, mcap.with_suffix(".core.toml"))
        env = core_env(rig)
        log = mcap.with_suffix(".core.log")
        rig.attach_core(lambda: CoreProcess(core_toml, log, env))
        try:
            rig.run(duration)
        except StartUpError as exc:
            print(f"lead-hil replay: {exc}", file=sys.stderr)
            return 1
    replayed = recording.read(mcap)
    print(f"replayed {args.recording} into {mcap}: {len(replayed.cycles)} of {len(rec.cycles)} cycles, "
          f"{len(replayed.master_frames())} of {len(rec.master_frames())} frames from the core")
    # the frames of the cycles both rigs waited for; what follows is each core's stop as its run ended
    until = min(rec.answered_until(spec.cycle_lag), replayed.answered_until(spec.cycle_lag))
    divergence = compare(rec, replayed, until=until)
    if divergence is None:
        print("no divergence: the core's frames on the bus (bus times, ids, data) and every cycle's outputs "
              "and command agree")
        return 0
    print(divergence)
    return 1
