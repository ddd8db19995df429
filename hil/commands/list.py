"""`lead-hil list`: the scenarios `lead-hil run` knows and the rig's devices, one line each (the first
sentence of its module's docstring), each device as the rig file has it (emulated or real), and every
kind of fault a run can be given (`--fault KIND@START[+DURATION][:KEY=VALUE,...]`, a rig file's
[[faults]])."""

from __future__ import annotations

import argparse
import inspect
from typing import Any

from hil import arguments, rigfile
from hil.devices import DEVICES
from hil.fault_kinds import KINDS
from hil.scenarios import SCENARIOS

WIDTH = 96  # characters of a description shown


def first_sentence(obj: object) -> str:
    """The first sentence of the docstring of the module that defines `obj`."""
    module = inspect.getmodule(obj)
    doc = " ".join((inspect.getdoc(module) or "").split())
    sentence = doc.split(". ")[0].rstrip(".")
    return sentence if len(sentence) <= WIDTH else sentence[: WIDTH - 3] + "..."


def register(sub: Any) -> None:
    p = sub.add_parser("list", help="the scenarios and the devices", description=__doc__)
    p.add_argument("--env", type=arguments.config_file, default=rigfile.DEFAULT_PATH,
                   help="rig file (TOML; default: all emulated, hil/data/rig.toml)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    spec = rigfile.load(args.env)
    print("scenarios (lead-hil run NAME):")
    width = max(len(n) for n in SCENARIOS)
    for name, s in sorted(SCENARIOS.items()):
        about = first_sentence(s.policy).removeprefix(f"Scenario `{name}`: ")
        print(f"  {name.ljust(width)}  {s.mode:9}  {about}")
    print(f"devices ({spec.file}):")
    width = max(len(n) for n in DEVICES)
    for name, device in DEVICES.items():
        how = "emulated" if spec.devices[name].emulated else "real"
        print(f"  {name.ljust(width)}  {how:8}  {first_sentence(type(device))}")
    print("faults (--fault KIND@START[+DURATION][:target=NAME,KEY=VALUE,...]; START: s from the "
          "scenario's start):")
    width = max(len(n) for n in KINDS)
    for name, kind in KINDS.items():
        params = " ".join(f"{p.name}={p.default:g}" if isinstance(p.default, float)
                          else f"{p.name}={p.default}" for p in kind.params)
        lasts = "+DURATION" if kind.needs_duration else "event"
        print(f"  {name.ljust(width)}  {lasts:9}  {kind.help}; on {'|'.join(kind.targets)}"
              + (f" [{params}]" if params else ""))
    return 0
