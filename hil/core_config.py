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
from hil.devices import DEVICES
from hil.rig import Rig, Scenario

_BARE = re.compile(r"[A-Za-z0-9_-]+")


def core_config(rig: Rig) -> dict[str, Any]:
    """The core's configuration (core/app_config.py's schema, as on the robot) for this rig's ports."""
    spec = rig.spec
    cfg: dict[str, Any] = {"description": str(description.DEFAULT_PATH)}
    for name, device in DEVICES.items():
        d = spec.devices[name]
        key, table = device.core_section(d, rig.where[name] if d.emulated else d.where, not spec.realtime)
        cfg[key] = table
    if not spec.realtime:
        # the core's wall-clock bounds, as long as the rig's own: in lockstep the rig's speed, not the
        # devices', decides how long the wall clock sees the master silent
        cfg["timing"] = {"startup_timeout": spec.core_startup_timeout,
                         "master_timeout": max(10.0, spec.core_timeout)}
    if spec.skeleton_coast is not None:
        cfg.setdefault("timing", {})["skeleton_coast"] = spec.skeleton_coast
    if rig.telemetry is not None:
        cfg["telemetry"] = {"socket": str(rig.telemetry.path)}
    cfg["navigation"] = navigation_table(rig.scenario)
    return cfg


def navigation_table(scenario: Scenario) -> dict[str, Any]:
    """The core's [navigation]: the scenario's mode, and its course in the waypoints mode (the core
    refuses a course in any other)."""
    table: dict[str, Any] = {"mode": scenario.mode}
    if scenario.mode == "waypoints":
        table |= {"waypoints": [[float(x), float(y)] for x, y in scenario.waypoints], "laps": scenario.laps}
    return table


def core_env(rig: Rig) -> dict[str, str]:
    """Environment variables for the core process."""
    env: dict[str, str] = {}
    for name, where in rig.ports().items():
        env |= DEVICES[name].core_env(where)
    return env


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
