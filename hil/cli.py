"""`lead-hil`: the harness's command line. Each module in hil/commands/ adds one subcommand."""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

import hil.commands


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="lead-hil", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(hil.commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"hil.commands.{info.name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    rc: int = args.func(args)
    return rc


if __name__ == "__main__":
    sys.exit(main())
