"""`lead-hil replay RECORDING`: the recording's device side played back to a fresh core process in
lockstep (hil.replay), recorded again, and the core's outputs compared with the recorded ones.
Exit status 0 if they agree, 1 at the first divergence (printed), 2 for an unusable recording (a
recording cut short: `lead-hil recover` it first) or an existing output without --force."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from core.config import ConfigError
from hil import rigfile
from hil.core_config import core_env, write_core_config
from hil.coreside.process import CoreProcess
from hil.coreside.startup import StartUpError
from hil.recording import reader
from hil.replay import compare, replay_rig
from hil.rigfile import RigSpec
from hil.run import exit_codes
from hil.run.folder import run_folder
from hil.run.interrupts import Interrupts
from hil.run.outcome import fail, guarded, start_failed
from hil.run.output import OutputExists, claim


def register(sub: Any) -> None:
    p = sub.add_parser("replay", help="replay a recording's device bytes into a fresh core and compare",
                       description=__doc__, epilog=exit_codes.EPILOG)
    p.add_argument("recording", type=Path, help="an MCAP file written by `lead-hil run` (lockstep)")
    p.add_argument("--env", type=Path, default=rigfile.DEFAULT_PATH, help="rig file (its clock and core)")
    p.add_argument("--out", type=Path, default=None,
                   help="directory for the replay's recording, NAME-replay.mcap (default: the recording's)")
    p.add_argument("--force", action="store_true", help="overwrite the replay's recording if it exists")
    p.set_defaults(func=run)


def _fail(message: object) -> None:
    fail("replay", message)


def missing_devices(rec: reader.Recording, spec: RigSpec) -> list[str]:
    """The devices a replay would play (emulated in `spec`) whose device side `rec` does not hold."""
    recorded = rec.emulated()
    if recorded is None:
        return []
    return [name for name in spec.devices if spec.emulated(name) and name not in recorded]


def run(args: argparse.Namespace) -> int:
    try:
        spec = rigfile.load(args.env, realtime=False, core=True)
    except ConfigError as exc:
        _fail(exc)
        return exit_codes.USAGE
    try:
        rec = reader.read(args.recording)
    except (OSError, reader.RecordingError) as exc:
        _fail(f"{args.recording}: {exc}")
        return exit_codes.USAGE
    if missing := missing_devices(rec, spec):
        _fail(f"{args.recording}: {', '.join(missing)} real in the recorded rig: the recording has not "
              "their device side, and a replay plays every device (a mixed-rig replay is not supported)")
        return exit_codes.USAGE
    if not rec.cycles:
        _fail(f"{args.recording}: no /core/cycle telemetry: not a run with the core")
        return exit_codes.USAGE
    if rec.core_wait is None or rec.cycling is None:
        _fail(f"{args.recording}: no /rig/core_wait or `cycling` event: not a lockstep run with the core")
        return exit_codes.USAGE
    try:
        mcap = claim((args.out or args.recording.parent) / f"{args.recording.stem}-replay.mcap", args.force)
    except OutputExists as exc:
        _fail(exc)
        return exit_codes.USAGE
    return guarded("replay", mcap, lambda interrupts: _replay(rec, spec, mcap, interrupts))


def _replay(rec: reader.Recording, spec: RigSpec, mcap: Path, interrupts: Interrupts) -> int:
    # the recorded run ended at the boundary of the last cycle its rig waited for (hil.rig): the replay
    # waits for as many (the telemetry also has the cycles the core ran ahead, which nobody waited for)
    assert rec.core_wait is not None and rec.cycling is not None
    boundaries = rec.core_wait["cycles"] + rec.core_wait.get("skipped_cycles", 0)  # and those it skipped
    duration = (boundaries - 1) * rec.cycling["period"] + spec.cycle_lag
    with run_folder("replay") as work, replay_rig(spec, rec, Path(work), mcap) as rig:
        interrupts.arm(rig)
        core_toml = write_core_config(rig, mcap.with_suffix(".core.toml"))
        env = core_env(rig)
        log = mcap.with_suffix(".core.log")
        rig.attach_core(lambda: CoreProcess(core_toml, log, env))
        try:
            rig.run(duration)
        except StartUpError as exc:
            _fail(exc)
            return start_failed(rig)
        finally:
            interrupts.settle()
    if interrupts.signum is not None:
        _fail(f"interrupted; what was replayed is in {mcap}")
        return exit_codes.interrupted(interrupts.signum)
    replayed = reader.read(mcap)
    print(f"replayed {rec.path} into {mcap}: {len(replayed.cycles)} of {len(rec.cycles)} cycles, "
          f"{len(replayed.master_frames())} of {len(rec.master_frames())} frames from the core")
    # the frames of the cycles both rigs waited for; what follows is each core's stop as its run ended
    until = min(rec.answered_until(spec.cycle_lag), replayed.answered_until(spec.cycle_lag))
    divergence = compare(rec, replayed, until=until)
    if divergence is None:
        print("no divergence: the core's frames on the bus (bus times, ids, data) and every cycle's outputs "
              "and command agree")
        return exit_codes.OK
    print(divergence)
    return exit_codes.FAILED
