"""The rig's watch over the processes a run waits on (what a run shows its user: hil.run.progress).

A dead peer must end the run, not slow it: a lockstep rig whose core has died would wait out its cycle
timeout at every cycle boundary (the tester's run crawled 1.3 s of world time in 3 min 43 s). So must a
core that lives but answers nothing (hung, stopped; or the hub that carries its frames gone):
SILENT_CYCLES unanswered in a row end the run. `check` is called at every event of the rig's loop and
looks about once per ms of wall time (a waitpid per process, a few us); it raises `PeerDied` naming the
process, how it ended and, for the core, its log."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Protocol

from hil.peer_died import PeerDied, how_it_ended

if TYPE_CHECKING:
    from hil.coreside.gate import CoreGate
    from hil.coreside.process import CoreProcess
    from hil.delivery.process import DeliveryProcess
    from hil.recording.process import RecorderProcess
    from hil.rigfile import RigSpec
    from pybullet_world.world import World

SILENT_CYCLES = 5  # cycles in a row a living core may leave unanswered before the run is ended
CHECK = 0.001  # s of wall time between looks


class Watched(Protocol):
    """What the watch reads of a rig: its peers and where its world is."""

    spec: RigSpec
    world: World
    core: CoreProcess | None
    recorder: RecorderProcess
    deliveries: list[DeliveryProcess]
    gate: CoreGate | None


class RunWatch:
    def __init__(self, rig: Watched) -> None:
        self.rig = rig
        self._last = -1.0
        self._answered = -1  # the core's answered cycles at the last look
        self._timeouts_then = 0  # the cycle wait's timeouts when that count last moved

    def check(self) -> None:
        """Raise PeerDied if the core, the recorder's process or a delivery worker has ended. At most one
        look per CHECK s of wall time."""
        if (now := time.monotonic()) - self._last < CHECK:
            return
        self._last = now
        rig = self.rig
        core = rig.core
        if core is not None and (status := core.proc.poll()) is not None:
            tail = core.tail()
            raise PeerDied(f"the core's process ended mid-run ({how_it_ended(status)}) at "
                           f"{rig.world.t:.3f} s of world time; its log {core.log}"
                           + (f" ends:\n{tail}" if tail else " is empty"))
        self._silence(rig)
        if (status := rig.recorder.poll()) is not None:
            raise PeerDied(rig.recorder.ended(status))
        for d in rig.deliveries:
            if d.proc is not None and d.proc.poll() is not None:
                raise d.ended()

    def _silence(self, rig: Watched) -> None:
        """A core that lives but answers no cycle (hung, stopped, or its frames lost on the way) would
        make a lockstep rig wait out every cycle's timeout: SILENT_CYCLES in a row end the run."""
        wait = None if rig.gate is None else rig.gate.cycles
        if rig.core is None or wait is None:
            return
        if wait.answered != self._answered:
            self._answered, self._timeouts_then = wait.answered, len(wait.timeouts)
        elif (silent := len(wait.timeouts) - self._timeouts_then) >= SILENT_CYCLES:
            raise PeerDied(f"the core (pid {rig.core.proc.pid}, alive) has answered none of the last "
                           f"{silent} cycles within {rig.spec.core_timeout} s each, at {rig.world.t:.3f} s "
                           f"of world time; its log: {rig.core.log}")
