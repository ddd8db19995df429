"""`lead-hil emulate DEVICE`: one emulated device for a bench. Devices are the modules in hil/emulate/."""

from __future__ import annotations

import importlib
import pkgutil
from typing import Any

import hil.emulate


def register(sub: Any) -> None:
    parser = sub.add_parser("emulate", help="run one emulated device in real time for a bench")
    devices = parser.add_subparsers(dest="device", required=True, metavar="DEVICE")
    for info in sorted(pkgutil.iter_modules(hil.emulate.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"hil.emulate.{info.name}")
        p = devices.add_parser(module.DEVICE, help=module.HELP)
        module.add_arguments(p)
        p.set_defaults(func=module.run)


