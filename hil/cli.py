"""`lead-hil`: the harness's command line. Each module in hil/commands/ adds one subcommand."""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from typing import NoReturn

import hil.commands
from core.config import ConfigError
from hil.ports.pty import LinkError
from hil.ports.tcp import ListenError


class OneLineParser(argparse.ArgumentParser):
    """A usage error is one line on stderr (the usage itself is --help's)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="lead-hil", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(hil.commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"hil.commands.{info.name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    # what a command's input can still get wrong once parsed: one line each, never a traceback
    try:
        rc: int = args.func(args)
    except ConfigError as exc:
        print(f"lead-hil {args.command}: configuration error: {exc}", file=sys.stderr)
        return 2
    except (LinkError, ListenError) as exc:
        print(f"lead-hil {args.command}: {exc}", file=sys.stderr)
        return 1
    return rc


if __name__ == "__main__":
    sys.exit(main())
