"""Replay: a recording's device side played back to a fresh core process in lockstep, and the core's
outputs compared with the recorded ones.

Each serial port plays its recorded device bytes at their recorded times, each chunk only once the host
has sent as many bytes as it had sent before that chunk in the recording (a reply never comes before
its command); the Kinect's recorded depth images are encoded again as the emulator's frames, after the
host's mode request; the drives' recorded frames (TPDOs, SDO replies, heartbeats) go on the bus at their
recorded times, each once the master has put on the bus as many frames as it had before it. Everything
else is the lockstep rig's (hil.rig, hil.coreside.startup): the same hub, clock, cycle boundaries and start-up
rule, so a core that behaves as the recorded one answers with the same frames at the same bus times.
The world is not simulated: what the devices saw is in their bytes.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil.devices import DEVICES
from hil.devices.base import Build
from hil.recording.reader import Frame, Recording
from hil.recording.writer import Records
from hil.rig import Rig, Scenario
from hil.rigfile import RigSpec
from hil.truth_cache import TruthCache
from pybullet_world.policy import ScriptedPolicy
from pybullet_world.world import PHYSICS_HZ


class ReplayWorld:
    """Stands in for the world: no physics, but its steps' times, at which the recorded rig stepped its
    drives and let its clock stand for the core: the same event grid makes the same bus times."""

    def __init__(self) -> None:
        self.dt, self.t = 1.0 / PHYSICS_HZ, 0.0

    def step(self) -> None:
        self.t += self.dt

    hold = step

    def close(self) -> None:
        return None


def replay_scenario(recording: Recording) -> Scenario:
    """No user and no scripted drive; the core's [navigation] as the recorded run's ("run" metadata; a
    recording from before it was recorded is a lead-mode run's)."""
    run = recording.metadata.get("run", {})
    waypoints = json.loads(run.get("waypoints", "[]"))
    return Scenario("replay", lambda spec: ScriptedPolicy([]), lambda t: (0.0, 0.0),
                    mode=run.get("mode", "lead"), waypoints=tuple((float(x), float(y)) for x, y in waypoints),
                    laps=int(run.get("laps", "1")))


class ReplayStage:
    """What a replay runs: the stand-in world and each device's recorded side on a fresh port."""

    def __init__(self, spec: RigSpec, recording: Recording) -> None:
        self.spec, self.recording = spec, recording
        self.world = ReplayWorld()

    def warm_up(self) -> None:
        """No world to cast rays in and no sensing: nothing to compile."""

    def build(self, b: Build) -> None:
        for name, device in DEVICES.items():
            device.replay(b, self.spec.devices[name], self.recording)

    def record_truth(self, t: float, truth: TruthCache, recorder: Records) -> None:
        """The recording has the world's truth; the replay adds none."""


def replay_rig(spec: RigSpec, recording: Recording, workdir: Path, mcap: Path) -> Rig:
    """A lockstep rig that plays `recording` back (attach a core, then `run`)."""
    return Rig(spec, replay_scenario(recording), workdir, mcap, lambda desc: ReplayStage(spec, recording))


@dataclass(frozen=True)
class Divergence:
    what: str  # "bus" (the core's frames), "cycle" (its telemetry) or "answered" (the cycles waited for)
    index: int
    t: float
    recorded: Any
    replayed: Any

    def __str__(self) -> str:
        return (f"first divergence: {self.what} #{self.index} at t = {self.t:.6f} s\n"
                f"  recorded: {self.recorded}\n  replayed: {self.replayed}")


CYCLE_KEYS = ("t", "k", "outputs", "command")  # what a cycle decided (not its CPU time or wall rate)


def compare(recorded: Recording, replayed: Recording, until: float = math.inf) -> Divergence | None:
    """The first difference between the core's outputs in two lockstep recordings, in what both rigs
    waited for: its frames on the bus (bus time, id, data), those its rig had released by the run's end
    (without that record, those up to bus time `until`); each cycle's outputs and command (the telemetry
    also has cycles the core ran ahead, which the run's end cut short anywhere); then the cycles waited
    for and which of them the core answered in time. Without the rigs' record of their waits, a shorter
    side ends the comparison."""
    (a, exact_a), (b, exact_b) = (_answered_frames(r, until) for r in (recorded, replayed))
    wa, wb = _waits(recorded), _waits(replayed)
    for i, (x, y) in enumerate(itertools.zip_longest(a, b)):
        if x is None or y is None:
            if exact_a and exact_b and wa == wb:  # as many cycles, but one core sent a frame more
                return Divergence("bus", i, (x or y).end, _frame(x), _frame(y))
            break  # the cycles waited for differ (below), or a shorter side ends it
        if (x.end, x.can_id, x.data) != (y.end, y.can_id, y.data):
            return Divergence("bus", i, min(x.end, y.end), _frame(x), _frame(y))
    n = min(len(wa), len(wb)) if wa is not None and wb is not None else math.inf
    p, q = ([_decided(c) for c in r.cycles if c["k"] < n] for r in (recorded, replayed))
    for i, (cp, cq) in enumerate(itertools.zip_longest(p, q) if n < math.inf else zip(p, q, strict=False)):
        if cp != cq:
            return Divergence("cycle", i, float(min(c["t"] for c in (cp, cq) if c is not None)), cp, cq)
    if wa is not None and wb is not None and wa != wb:
        k = next(i for i, (x, y) in enumerate(itertools.zip_longest(wa, wb)) if x != y)
        cycling = recorded.cycling or {"first": math.nan, "period": math.nan}
        return Divergence("answered", k, cycling["first"] + k * cycling["period"],
                          _waited(recorded), _waited(replayed))
    return None


def _answered_frames(r: Recording, until: float) -> tuple[list[Frame], bool]:
    """The core's frames to compare, and whether they are exactly those its rig released for the start-up
    and the cycles it waited for (the hub released them in the order they came)."""
    frames = r.master_frames()
    released = None if r.core_wait is None else r.core_wait.get("frames")
    if released is None:
        return [f for f in frames if f.end <= until], False
    return frames[:released], True


def _decided(cycle: dict[str, Any]) -> dict[str, Any]:
    return {k: cycle.get(k) for k in CYCLE_KEYS}


def _waits(r: Recording) -> list[bool] | None:
    """Per cycle a lockstep rig waited for (the core's k from 0): whether the core answered it in time."""
    if r.core_wait is None:
        return None
    late = set(r.core_wait["timeouts"])  # 1-based, as the rig counts them
    return [n not in late for n in range(1, r.core_wait["cycles"] + 1)]


def _waited(r: Recording) -> str:
    assert r.core_wait is not None
    return f"{r.core_wait['cycles']} cycles waited for, timed out on {r.core_wait['timeouts'] or 'none'}"


def _frame(f: Frame | None) -> str:
    if f is None:
        return "none"
    return f"id 0x{f.can_id:03X} data {f.data.hex()} at {f.end:.6f} s"
