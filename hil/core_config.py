"""The core's configuration for a rig: where the core finds each device (a pty path or pyserial URL,
python-can options, an OpenNI2 URI), written as TOML.

The core's production schema is being defined on another branch (`python -m core --config FILE`);
`core_config` is the one place that knows it, so the merge aligns this function and nothing else. It
holds only what the rig knows; everything else the core takes from its own defaults (robot.toml, the
drivers' files). Environment the core process needs (the Kinect plugin's socket) is in `core_env`.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from core import description
from firmware_emulators.cia402 import EDS_PATH
from hil.openni2_folder import FOLDER, SOCKET_ENV
from hil.rig import NODES, Rig

EMULATED_KINECT_URI = "emu://kinect"
_BARE = re.compile(r"[A-Za-z0-9_-]+")


def core_config(rig: Rig) -> dict[str, Any]:
    """The core's configuration (core/app_config.py's schema, as on the robot) for this rig's ports."""
    spec = rig.spec
    where = {link.name: link.where for link in rig.links}

    def port(name: str) -> str:
        if spec.emulated(name):
            return where[name]
        real = spec.devices[name].where
        assert isinstance(real, str), f"{name}: a serial device is found by a path or URL"
        return real

    cfg: dict[str, Any] = {"description": str(description.DEFAULT_PATH)}
    imu_model = spec.devices["mti"].options.get("model", "mti-1g") if spec.emulated("mti") else "mti-1g"
    cfg["imu"] = {"model": imu_model, "port": port("mti")}
    # the models the rig emulates, named as the core's schema names them
    for name, model in (("encoders", "mae2-board-v1"), ("laser", "utm-30lx"), ("stargazer", "hld1")):
        cfg[name] = {"model": model, "port": port(name)}
    if spec.emulated("stargazer") and not spec.realtime:
        # lockstep start-up runs device time slower than the wall (hil.startup): SetEnd's 2.5 s of
        # device time need more than the default 100 reads of 0.05 s
        cfg["stargazer"]["reply_reads"] = 2000
        cfg["stargazer"]["byte_gap"] = 0.0  # the emulator takes bytes at any rate (time stands still)
    if spec.emulated("kinect"):
        cfg["kinect"] = {"source": EMULATED_KINECT_URI, "openni2": str(FOLDER),
                        "mode": spec.devices["kinect"].options["resolution"]}
    else:
        cfg["kinect"] = {"source": spec.devices["kinect"].where}
    cfg["drives"] = {"eds": str(EDS_PATH), "left_node": NODES[0], "right_node": NODES[1],
                     "can": rig.can_options()}
    if not spec.realtime:
        # the core's wall-clock bounds, as long as the rig's own: in lockstep the rig's speed, not the
        # devices', decides how long the wall clock sees the master silent
        cfg["timing"] = {"startup_timeout": spec.core_startup_timeout,
                         "master_timeout": max(10.0, spec.core_timeout)}
        # and a drive's SDO reply comes when the rig has stepped to it: a loaded host held it past the
        # 0.5 s default, and canopen's second request changed the frames on the bus (issue 13)
        cfg["drives"]["sdo_timeout"] = max(10.0, spec.core_timeout)
    if rig.telemetry is not None:
        cfg["telemetry"] = {"socket": str(rig.telemetry.path)}
    return cfg


def core_env(rig: Rig) -> dict[str, str]:
    """Environment variables for the core process."""
    where = rig.ports()
    return {SOCKET_ENV: where["kinect"]} if "kinect" in where else {}


def _string(s: str) -> str:
    """A TOML basic string: quote and backslash escaped, control characters (and DEL) as \\uXXXX."""
    out = []
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _key(k: str) -> str:
    return k if _BARE.fullmatch(k) else _string(k)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"no TOML for {v!r}")


def to_toml(data: Mapping[str, Any], prefix: str = "") -> str:
    """Plain values first, then one [table] per mapping (what tomllib reads back as the same dict)."""
    lines = [f"{_key(k)} = {_value(v)}" for k, v in data.items() if not isinstance(v, Mapping)]
    out = "\n".join(lines) + ("\n" if lines else "")
    for k, v in data.items():
        if isinstance(v, Mapping):
            name = f"{prefix}.{_key(k)}" if prefix else _key(k)
            out += f"\n[{name}]\n" + to_toml(v, name)
    return out


def write_core_config(rig: Rig, path: str | Path) -> Path:
    p = Path(path)
    p.write_text("# Written by the rig (hil/core_config.py) for this run's devices.\n"
                 + to_toml(core_config(rig)))
    return p
