"""One fault: parsed from `KIND@START[+DURATION][:KEY=VALUE,...]` (the command line) or from a rig file's
[[faults]] table, printed back in the same form, and as JSON for the recording. START and DURATION are
seconds from the scenario's start; `target=NAME` among the parameters picks another target than the
kind's first."""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from core.config import ConfigError, Section
from hil.faults.kind import FaultKind

COMMAND_LINE = "command line"
MAX_TIME = 86_400.0  # s: a day of world time bounds START and DURATION
_TEXT = re.compile(r"(?P<kind>[a-z0-9_.-]+)@(?P<start>[^+:]+)(?:\+(?P<duration>[^:]+))?(?::(?P<params>.*))?")


@dataclass(frozen=True)
class Fault:
    kind: str
    target: str
    start: float  # s from the scenario's start
    duration: float  # s; 0 for an event
    params: Mapping[str, float | str] = field(default_factory=dict)

    @property
    def end(self) -> float:
        return self.start + self.duration

    def text(self) -> str:
        """The command-line form (parse(text()) gives the same fault)."""
        out = f"{self.kind}@{self.start!r}" + (f"+{self.duration!r}" if self.duration else "")
        params = [f"target={self.target}", *(f"{k}={v!r}" if isinstance(v, float) else f"{k}={v}"
                                             for k, v in self.params.items())]
        return out + ":" + ",".join(params)

    def to_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "target": self.target, "start": self.start, "duration": self.duration,
                "params": dict(self.params)}


def _value(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text


def parse(text: str, kinds: Mapping[str, FaultKind]) -> Fault:
    """A fault from its command-line form; ConfigError names `--fault TEXT` and the bad part."""
    m = _TEXT.fullmatch(text.strip())
    if m is None:
        raise ConfigError(COMMAND_LINE, f"--fault {text}", "expected KIND@START[+DURATION][:KEY=VALUE,...]")
    data: dict[str, Any] = {"kind": m["kind"], "start": _value(m["start"])}
    if m["duration"] is not None:
        data["duration"] = _value(m["duration"])
    params: dict[str, Any] = {}
    for item in (m["params"] or "").split(","):
        if not item:
            continue
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise ConfigError(COMMAND_LINE, f"--fault {text}", f"parameter {item!r} is not KEY=VALUE")
        params[key.strip()] = _value(value.strip())
    if "target" in params:
        data["target"] = str(params.pop("target"))
    data["params"] = params
    return from_section(Section(data, COMMAND_LINE, f"--fault {text}"), kinds)


def from_section(sec: Section, kinds: Mapping[str, FaultKind]) -> Fault:
    """A fault from one [[faults]] table: kind, start, duration, target, [params]."""
    name = sec.text("kind")
    kind = kinds.get(name)
    if kind is None:
        raise sec.error("kind", f"unknown fault kind {name!r} (`lead-hil list` names them)")
    start = sec.number("start", min=0.0, max=MAX_TIME)
    duration = sec.number("duration", 0.0, min=0.0, max=MAX_TIME)
    if kind.needs_duration and duration == 0.0:
        raise sec.error("duration", f"{name} lasts: give it a duration (KIND@START+DURATION)")
    target = sec.text("target", kind.targets[0], choices=kind.targets)
    table = sec.optional_table("params")
    params = kind.read_params(table)
    table.finish()
    sec.finish()
    return Fault(name, target, start, duration, params)
