"""The run's faults in time order, and what a step of the rig's clock starts and ends.

Each step of the clock takes the edges that have come due since the last, so that steps of any length,
in lockstep or in real time, start and end each fault exactly once, and a replay that steps the same
times sees the same edges at the same steps."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from core.config import Section
from hil.faults.fault import Fault, from_section
from hil.faults.kind import FaultKind


@dataclass(frozen=True)
class Edge:
    time: float  # s from the scenario's start
    fault: Fault
    starts: bool  # False: the fault ends (a fault of duration 0 only starts)


class Schedule:
    def __init__(self, faults: Iterable[Fault]) -> None:
        self.faults = sorted(faults, key=lambda f: (f.start, f.kind, f.target))
        edges = [Edge(f.start, f, True) for f in self.faults]
        edges += [Edge(f.end, f, False) for f in self.faults if f.duration > 0]
        # at one instant, what ends goes before what starts (a fault handed on to the next)
        self._edges = sorted(edges, key=lambda e: (e.time, e.starts))
        self._next = 0  # the edges before it have been handed out

    def due(self, t: float) -> list[Edge]:
        """The edges at or before t (s from the scenario's start) not handed out yet, in time order."""
        start = self._next
        while self._next < len(self._edges) and self._edges[self._next].time <= t:
            self._next += 1
        return self._edges[start:self._next]

    def active(self, t: float) -> list[Fault]:
        """The faults that last and are on at time t (start <= t < end)."""
        return [f for f in self.faults if f.duration > 0 and f.start <= t < f.end]

    def to_json(self) -> dict[str, Any]:
        return {"faults": [f.to_json() for f in self.faults]}

    @classmethod
    def from_json(cls, data: Mapping[str, Any], kinds: Mapping[str, FaultKind]) -> Schedule:
        """The schedule a recording holds, read back as a rig file's [[faults]] (a replay's)."""
        return cls(from_section(Section(f, "recording", f"/faults/schedule[{i}]"), kinds)
                   for i, f in enumerate(data.get("faults", [])))
