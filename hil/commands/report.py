"""`lead-hil report RUN.mcap [--out DIR]`: the run as an HTML page, DIR/index.html (default RUN.report/
beside the recording), with PNG figures in the paper's style: the track, the outputs and gates over time,
the user-robot distance, and the scenario's metrics (docs/report.md). A recording cut short by a crash
is reported up to its cut, and the page says so."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from hil import arguments
from hil.recording.reader import RecordingError
from hil.report.build import default_out, write
from hil.run import exit_codes

EPILOG = (f"exit status: {exit_codes.OK} the page is written (also for a recording cut short), "
          f"{exit_codes.USAGE} the recording is missing, not an MCAP file or damaged, or the page cannot "
          "be written")


def register(sub: Any) -> None:
    p = sub.add_parser("report", help="a run's recording as an HTML page with the paper's figures",
                       description=__doc__, epilog=EPILOG)
    p.add_argument("recording", type=Path, help="the run's MCAP file (lead-hil run's SCENARIO-seedN.mcap)")
    p.add_argument("--out", type=arguments.out_dir, default=None,
                   help="the page's folder (default: RUN.report beside RUN.mcap)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    src: Path = args.recording
    out: Path = args.out or default_out(src)
    try:
        page, data = write(src, out)
    except RecordingError as exc:
        print(f"lead-hil report: {src}: {exc}", file=sys.stderr)
        return exit_codes.USAGE
    except OSError as exc:
        print(f"lead-hil report: {exc}", file=sys.stderr)
        return exit_codes.USAGE
    if data.cut_short:
        print(f"{src} was cut short: reported up to its cut", file=sys.stderr)
    print(f"report: {page}")
    return exit_codes.OK
