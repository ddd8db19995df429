"""A run's faults on the rig's clock: at each step the edges that came due go to the part of the rig
that acts them (an actor: the world, a link's line, the bus, an emulator), and each edge is recorded on
/faults/event with the time it took effect, so a recording says what was done to the run and when."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from hil.faults.fault import Fault
from hil.faults.schedule import Edge, Schedule

SCHEDULE_TOPIC = "/faults/schedule"
EVENT_TOPIC = "/faults/event"


class Actor(Protocol):
    def start(self, f: Fault) -> None: ...
    def end(self, f: Fault) -> None: ...


class InForce:
    """An actor whose faults act while they last: it keeps those in force, in the order they began."""

    def __init__(self) -> None:
        self.active: list[Fault] = []

    def start(self, f: Fault) -> None:
        self.active.append(f)

    def end(self, f: Fault) -> None:
        self.active.remove(f)


class JsonRecords(Protocol):
    def json(self, topic: str, t: float, data: Any) -> None: ...


class FaultRunner:
    def __init__(self, schedule: Schedule, actor_for: Callable[[Fault], Actor],
                 recorder: JsonRecords) -> None:
        """`actor_for(fault)`: who acts it on this rig (resolved for every fault now, so a fault that
        nothing on the rig can act fails before the run, not in the middle of it)."""
        self.schedule = schedule
        self.recorder = recorder
        self.actors = {id(f): actor_for(f) for f in schedule.faults}
        self.edges: list[tuple[float, Edge]] = []  # (rig time, edge) as they took effect

    def record_schedule(self, t: float) -> None:
        self.recorder.json(SCHEDULE_TOPIC, t, self.schedule.to_json())

    def step(self, t: float, origin: float) -> None:
        """Act every edge due by rig time t (the scenario started at rig time `origin`)."""
        for edge in self.schedule.due(t - origin):
            actor = self.actors[id(edge.fault)]
            (actor.start if edge.starts else actor.end)(edge.fault)
            self.edges.append((t, edge))
            self.recorder.json(EVENT_TOPIC, t, {
                **edge.fault.to_json(), "edge": "start" if edge.starts else "end",
                "scheduled": origin + edge.time})
