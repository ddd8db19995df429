"""What a run shows while it runs: the world time against the run's duration, the lockstep speed (world
s per wall s) and the time left. On a terminal one line, redrawn; in a log (CI's) a line at every tenth
of the run. The phases in which the world does not move are named as they begin, with how long they
have lasted: numba's kernels (compiled on a fresh checkout's first run, silently, for a minute or more)
and the core's start-up.

It runs on its own thread and only reads the rig (its world time, its core, the core's telemetry), so
the rig's loop does nothing for it; it is stopped before the rig closes."""

from __future__ import annotations

import threading
import time
from collections import deque
from types import TracebackType
from typing import TYPE_CHECKING, TextIO

from hil.run.numba_cache import uncached

if TYPE_CHECKING:
    from hil.rig import Rig

REDRAW = 0.25  # s of wall time between two draws of a terminal's line
STEP = 0.1  # share of the run between two lines in a log
HEARTBEAT = 30.0  # s of wall time between two lines of a phase that lasts, in a log
WINDOW = 10.0  # s of wall time over which the speed is measured
WIDTH = 24  # characters of the bar


def _compile_note(*packages: str) -> str | None:
    """What to say of numba's kernels in these packages, if it must compile some."""
    n = sum(len(uncached(p)) for p in packages)
    return None if not n else (f"numba compiles the kernels of {n} modules first (not in its cache: a "
                               "fresh checkout's first run, a minute or more; cached from then on)")


def _clock(s: float) -> str:
    s = round(s)
    return f"{s // 60}:{s % 60:02d}" if s >= 60 else f"{s} s"


class Progress:
    """Made before the rig is built (which loads the world's kernels), shown once it `follow`s it."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.tty = stream.isatty()
        self.rig: Rig | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="progress", daemon=True)
        self._core_note = _compile_note("core")
        self._phase: str | None = None
        self._phase_at = self._said_at = time.monotonic()
        self._samples: deque[tuple[float, float]] = deque()  # (wall, world time) while running
        self._next_step = STEP
        self._drawn = False  # a terminal's line is showing
        if (note := _compile_note("pybullet_world", "firmware_emulators")) is not None:
            self._line(f"rig: {note}")

    def follow(self, rig: Rig) -> Progress:
        """Show `rig`'s progress until the `with` ends (before the rig closes)."""
        self.rig = rig
        return self

    def __enter__(self) -> Progress:
        self._thread.start()
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._stop.set()
        self._thread.join()
        if kind is None:
            self.tick(time.monotonic())  # where the run ended (its last tenth, in a log)
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()

    def _loop(self) -> None:
        while not self._stop.wait(REDRAW if self.tty else 1.0):
            self.tick(time.monotonic())

    def phase(self) -> str:
        """kernels | power-on | core (its start-up) | running."""
        rig = self.rig
        assert rig is not None
        if rig.world.t == 0.0:
            return "kernels"
        if rig.spec.core and (rig.telemetry is None or rig.telemetry.cycling() is None):
            return "power-on" if rig.core is None else "core"
        return "running"

    def tick(self, now: float) -> None:
        phase = self.phase()
        if phase != self._phase:
            self._begin(phase, now)
        if phase == "running":
            self._running(now)
        elif self.tty:
            self._draw(f"{self._phase_text(phase)}: {_clock(now - self._phase_at)}")
        elif now - self._said_at >= HEARTBEAT:
            self._line(f"{self._phase_text(phase)}: {_clock(now - self._phase_at)} so far")
            self._said_at = now

    @staticmethod
    def _phase_text(phase: str) -> str:
        return {"kernels": "numba kernels", "power-on": "devices powering on", "core": "core start-up"}[phase]

    def _begin(self, phase: str, now: float) -> None:
        rig = self.rig
        assert rig is not None
        self._phase, self._phase_at, self._said_at = phase, now, now
        if phase == "core":
            note = "" if self._core_note is None else f"; {self._core_note}"
            self._line(f"core: starting up: it configures every device, the world waiting for it{note}")
        elif phase == "running" and rig.spec.core and rig.telemetry is not None:
            c = rig.telemetry.cycling()
            if c is not None:
                self._line(f"core: cycling from T_0 = {float(c['first']):.3f} s of world time")

    def _running(self, now: float) -> None:
        rig = self.rig
        assert rig is not None
        duration = rig.spec.duration
        done = min(max(rig.world.t - self._origin(), 0.0), duration)
        samples = self._samples
        if samples and done < samples[-1][1]:
            samples.clear()  # the rig's origin moved under us (real time: set a moment after `cycling`)
        samples.append((now, done))
        while now - samples[0][0] > WINDOW:
            samples.popleft()
        wall, world = now - samples[0][0], done - samples[0][1]
        # the speed and time left once there is a speed to tell (world s per wall s, in the last WINDOW)
        pace = "" if not world or not wall else (f", {world / wall:.2f}x, ETA "
                                                 + _clock((duration - done) * wall / world))
        share = done / duration
        if self.tty:
            bar = "#" * round(share * WIDTH)
            self._draw(f"[{bar:<{WIDTH}}] {done:.1f}/{duration:g} s of world time{pace}")
        elif share >= self._next_step - 1e-9:
            self._next_step = (int(share / STEP + 1e-9) + 1) * STEP
            self._line(f"run: {share:4.0%} {done:.1f}/{duration:g} s of world time{pace}")

    def _origin(self) -> float:
        """Where the run's duration counts from: in lockstep with a core its first cycle, T_0 (the rig
        sets its `origin` only once its start-up has ended, a while after the core said `cycling`)."""
        rig = self.rig
        assert rig is not None
        c = None if rig.telemetry is None or rig.gate is None else rig.telemetry.cycling()
        return rig.origin if c is None else float(c["first"])

    def _draw(self, text: str) -> None:
        self.stream.write(f"\r{text}\x1b[K")
        self.stream.flush()
        self._drawn = True

    def _line(self, text: str) -> None:
        """A line that stays (a terminal's bar is drawn again below it)."""
        self.stream.write(("\r\x1b[K" if self._drawn else "") + text + "\n")
        self.stream.flush()
        self._drawn = False
