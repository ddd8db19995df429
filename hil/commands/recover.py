"""`lead-hil recover RECORDING`: a recording cut short (its run killed outright, before the summary was
written) copied, every whole record, into a finished file that any MCAP reader opens
(hil.recording.writer.recover). The output is RECORDING's name with -recovered (or --out); an existing
one is kept unless --force."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from hil.recording import reader
from hil.recording.writer import recover
from hil.run import exit_codes
from hil.run.output import OutputExists, claim


def register(sub: Any) -> None:
    p = sub.add_parser("recover", help="save what a recording cut short holds into a finished file",
                       description=__doc__, epilog=exit_codes.EPILOG)
    p.add_argument("recording", type=Path, help="an MCAP file whose run was killed before it finished it")
    p.add_argument("--out", type=Path, default=None, help="the finished file (default: NAME-recovered.mcap)")
    p.add_argument("--force", action="store_true", help="overwrite the output if it exists")
    p.set_defaults(func=run)


def _fail(message: str) -> int:
    print(f"lead-hil recover: {message}", file=sys.stderr)
    return exit_codes.USAGE


def run(args: argparse.Namespace) -> int:
    src: Path = args.recording
    out: Path = args.out or src.with_name(f"{src.stem}-recovered.mcap")
    try:
        reader.check(src)
    except reader.CutShort:
        pass
    except reader.RecordingError as exc:
        return _fail(f"{src}: {exc}")
    except OSError as exc:
        return _fail(str(exc))
    else:
        print(f"{src} is finished already: copying its records all the same", file=sys.stderr)
    if out.exists() and out.resolve() == src.resolve():
        return _fail(f"{out}: the output must not be the recording itself")
    try:
        claim(out, args.force)
        saved = recover(src, out)
    except (OutputExists, OSError) as exc:
        return _fail(str(exc))
    print(f"recovered {saved} messages of {src} into {out}")
    return exit_codes.OK if saved else exit_codes.FAILED
