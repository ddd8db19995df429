"""Runs the emulated Kinect for OpenNI2 programs: the emulator on a Unix socket, paced by the wall clock,
the truth rendered for the mode the driver asked for. Used by `lead-hil emulate kinect` and the tests."""

from __future__ import annotations

import select
import threading
import time
from collections.abc import Callable
from pathlib import Path

from core.drivers.kinect import KinectDriver, KinectError
from firmware_emulators.kinect import FPS, DepthTruth, KinectEmulator
from firmware_emulators.kinect_wire import Mode, decode_frame
from hil.ports.unix_socket import UnixSocketServer

# (harness time s, mode) -> the scene's true depth, at the mode's size or the native 640x480
Truth = Callable[[float, Mode], DepthTruth]


class KinectFeed:
    """A background thread stepping `emulator` on `server` (the transport, closed by whoever opened it).
    `sent` keeps the last `keep` frame messages by frame index, so a test can match what an OpenNI2
    program received."""

    def __init__(self, emulator: KinectEmulator, server: UnixSocketServer, truth: Truth, *, keep: int = 0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.emulator = emulator
        self.server = server
        self._truth = truth
        self._keep = keep
        self._clock = clock
        self.sent: dict[int, bytes] = {}
        self.last_sent: int | None = None  # frame index of the last frame sent
        # Frames still to send (None: no limit); frames due beyond it are rendered but not sent, so that
        # a recording gets exactly the frames asked for.
        self.budget: int | None = None
        self.error: BaseException | None = None
        self.skipped = 0  # frames not rendered in time
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="kinect-feed", daemon=True)

    def start(self) -> KinectFeed:
        self._thread.start()
        return self

    def _run(self) -> None:
        try:
            t0 = self._clock()
            while not self._stop.is_set():
                due = self.emulator.next_event()
                now = self._clock() - t0
                wait = 0.005 if due is None else min(0.005, max(0.0, due - now))
                ready, _, _ = select.select([self.server.fileno()], [], [], wait)
                rx = self.server.read() if ready else b""
                now = self._clock() - t0
                due = self.emulator.next_event()
                if due is not None and due <= now and self.emulator.mode is not None:
                    # One frame per pass, and frames more than one period late are skipped: when
                    # rendering is slower than 30 fps, frames are dropped, not queued.
                    self.skipped += self.emulator.skip(now - 1.0 / FPS)
                    now = self.emulator.next_event() or now
                    self.emulator.set_truth(self._truth(now, self.emulator.mode))
                for emission in self.emulator.step(now, rx):
                    if self.budget is not None:
                        if self.budget <= 0:
                            continue
                        self.budget -= 1
                    if self._keep:  # kept before it is sent, so a reader never sees a frame not yet kept
                        self.sent[decode_frame(emission.data).index] = emission.data
                        while len(self.sent) > self._keep:
                            del self.sent[min(self.sent)]
                    self.last_sent = decode_frame(emission.data).index  # before the host can see it
                    self.server.write(emission.data)
        except BaseException as exc:  # reported to whoever joins, not lost in a thread
            self.error = exc

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()
        if self.error is not None:
            raise RuntimeError("the Kinect feed failed") from self.error

    def __enter__(self) -> KinectFeed:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def record_frames(driver: KinectDriver, feed: KinectFeed, path: str | Path, frames: int) -> None:
    """Exactly `frames` frames from `feed` recorded by OpenNI2's Recorder on `driver`'s stream. The feed
    should hold frames back (budget 0) until now."""
    recording = driver.record(path)
    feed.budget = frames
    # The Recorder stores every frame the driver raises; the reader may skip some, so wait for the last.
    while feed.budget or driver.last_index is None or driver.last_index != feed.last_sent:
        if driver.read(timeout=5.0) is None:
            raise KinectError("the emulated Kinect sent no frame for 5 s")
    recording.stop(frames=frames)
