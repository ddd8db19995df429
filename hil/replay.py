"""Replay: a recording's device side played back to a fresh core process in lockstep, and the core's
outputs compared with the recorded ones.

Each serial port plays its recorded device bytes at their recorded times, each chunk only once the host
has sent as many bytes as it had sent before that chunk in the recording (a reply never comes before
its command); the Kinect's recorded depth images are encoded again as the emulator's frames, after the
host's mode request; the drives' recorded frames (TPDOs, SDO replies, heartbeats) go on the bus at their
recorded times, each once the master has put on the bus as many frames as it had before it. Everything
else is the lockstep rig's (hil.rig, hil.startup): the same hub, clock, cycle boundaries and start-up
rule, so a core that behaves as the recorded one answers with the same frames at the same bus times.
The world is not simulated: what the devices saw is in their bytes.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from firmware_emulators.kinect import FPS
from firmware_emulators.kinect_wire import encode_frame
from firmware_emulators.serial_device import Emission
from hil.canhub import BusFrame, CanHub, Fate, LocalNode
from hil.devices import KinectLink, SerialLink
from hil.pty import PtyPort
from hil.recording import Chunk, Frame, Recording
from hil.rig import NODES, Rig, Scenario
from hil.rigfile import RigSpec
from hil.unix_socket import UnixSocketServer
from pybullet_world.policy import ScriptedPolicy
from pybullet_world.world import PHYSICS_HZ

NS = 1e-9  # a recording's times are whole nanoseconds: within this, a recorded time is the rig's


class ReplayDevice:
    """A SerialDevice that plays one port's recorded device chunks, each gated on the host's bytes."""

    def __init__(self, chunks: list[Chunk]) -> None:
        self._out: list[tuple[int, Chunk]] = []  # (host bytes before it, chunk)
        host = 0
        for c in chunks:
            if c.from_device:
                self._out.append((host, c))
            else:
                host += len(c.data)
        self.host = 0  # host bytes received so far
        self._i = 0
        self.mode: Any = None  # for KinectLink's checks: never renders
        self.baudrate = 0  # a recording has no line rate: its chunks keep their recorded times

    def set_truth(self, truth: Any) -> None:
        """The recording is the truth."""

    def next_event(self) -> float | None:
        if self._i < len(self._out) and self._out[self._i][0] <= self.host:
            return self._out[self._i][1].at
        return None

    def step(self, t: float, rx: bytes) -> list[Emission]:
        self.host += len(rx)
        out = []
        while (at := self.next_event()) is not None and at <= t + NS:
            c = self._out[self._i][1]
            out.append(Emission(c.t, c.data))  # written now, recorded at its own time
            self._i += 1
        return out

    @property
    def remaining(self) -> int:
        return len(self._out) - self._i


def kinect_chunks(requests: list[Chunk], depth: list[tuple[float, NDArray[np.uint16]]]) -> list[Chunk]:
    """The Kinect's wire, rebuilt: the host's mode requests and each recorded frame encoded as the
    emulator sent it (index counted from 1, timestamp its exposure tick)."""
    frames = [Chunk(t, True, encode_frame(i + 1, round(round(t * FPS) * 1_000_000 / FPS), d))
              for i, (t, d) in enumerate(depth)]
    # a frame follows the requests recorded before it (in time: the recording keeps them apart)
    return sorted([*requests, *frames], key=lambda c: (c.t, c.from_device))


class ReplayKinectLink(KinectLink):
    def step(self, t: float) -> list[Emission]:
        rx, self.rx = self.rx, b""
        return self.device.step(t, rx)


class ReplayNode:
    """One drive's recorded frames, each handed to the bus at its recorded start once the master has put
    as many frames on the bus as before it in the recording. One per drive, as the recorded rig had:
    each receives the other's frames, so the bus delivers to in-process nodes at the same times."""

    def __init__(self, node: LocalNode, number: int, frames: list[Frame]) -> None:
        self.node = node
        self._out: list[tuple[int, Frame]] = []
        master = 0
        for f in frames:
            if not f.from_node:
                master += 1
            elif f.can_id & 0x7F == number:
                self._out.append((master, f))
        self.master_seen = 0
        self._i = 0

    def record(self, f: BusFrame) -> None:  # a hub recorder: counts the master's frames on the bus
        if f.fate == Fate.RELAYED and not Frame(f.end, 0.0, f.can_id, f.data).from_node:
            self.master_seen += 1

    def _next(self) -> float | None:
        if self._i < len(self._out) and self._out[self._i][0] <= self.master_seen:
            f = self._out[self._i][1]
            return f.end - f.wire_time
        return None

    def step(self, t: float) -> None:
        """The frames due by t (a world step or a delivery, when the recorded drives stepped), each
        handed in at its recorded start."""
        self.node.receive(t)  # what the master sent is only counted
        while (start := self._next()) is not None and start <= t + NS:
            f = self._out[self._i][1]
            self.node.send(t if abs(start - t) <= NS else start, f.can_id, f.data)
            self._i += 1


class ReplayWorld:
    """Stands in for the world: no physics, but its steps' times, at which the recorded rig stepped its
    drives and let its clock stand for the core: the same event grid makes the same bus times."""

    def __init__(self) -> None:
        self.dt, self.t = 1.0 / PHYSICS_HZ, 0.0

    def step(self) -> None:
        self.t += self.dt

    hold = step

    def scene(self) -> None:
        return None

    def close(self) -> None:
        return None


REPLAY = Scenario("replay", lambda spec: ScriptedPolicy([]), lambda t: (0.0, 0.0))


class ReplayRig(Rig):
    def __init__(self, spec: RigSpec, recording: Recording, workdir: Path, mcap: Path) -> None:
        self.recording = recording
        self.nodes: list[ReplayNode] = []
        super().__init__(spec, REPLAY, workdir, mcap)

    def _make_world(self) -> Any:
        return ReplayWorld()

    def _warm_up(self) -> None:
        """No world to cast rays in and no sensing: nothing to compile."""

    def _build(self) -> None:
        rec = self.recording
        for name in ("mti", "encoders", "laser", "stargazer"):
            if name in rec.serial:
                pty = PtyPort(self.workdir / f"tty-{name}")
                self.links.append(SerialLink(name, ReplayDevice(rec.serial[name]), pty, lambda: None,
                                             self.recorder, str(pty.link)))
        if rec.depth:
            sock = UnixSocketServer(self.workdir / "kinect.sock")
            device = ReplayDevice(kinect_chunks(rec.kinect_requests, rec.depth))
            self.links.append(ReplayKinectLink("kinect", device, sock, lambda: None,  # type: ignore[arg-type]
                                               self.recorder, str(sock.path)))
        self.hub = CanHub(0, bitrate=int(self.spec.devices["drives"].options["bitrate"]),
                          clock=self.clock.now, stepped=True)
        self._can_recording()
        for number in NODES:
            node = ReplayNode(self.hub.attach(), number, rec.can)
            self.hub.add_recorder(node)
            self.nodes.append(node)
        self._core_wait()
        self.hub.start()

    def event(self, t: float) -> int:
        """As the recorded rig: the serial devices, and at each world step the drives' frames."""
        physics = t >= self.world.t + self.world.dt - 1e-12
        if physics:
            self.world.step()
        written = self.serial_step(t)
        if physics:
            self.can_step(t)
        return written

    def can_step(self, t: float) -> None:
        assert self.hub is not None
        with self.profile.part("hub"):
            self.hub.run_bus()
            for node in self.nodes:
                node.step(t)
            self.hub.run_bus()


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
