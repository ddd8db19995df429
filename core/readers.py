"""One reader thread per device: configure it as on the robot, then blocking reads with timeouts.

Each thread hands reports to the main thread through one queue: the device's identity once configured
(`Ready`), its samples (`Samples`: device-clock timestamps, untouched), failed reads (`Failed`). A device
that cannot be configured reports `Fatal` and the thread ends; a read that fails (an unplugged adapter)
is reported, and the thread waits one read timeout and tries again, so a silent device costs no CPU.
Only a device's error (`DeviceError`, or the port's OSError) is a device's: anything else a driver or
the tracker raises is a programming error, handed to the main thread (`Crashed`), which raises it.
"""

from __future__ import annotations

import dataclasses
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from core.drivers.encoder_board import EncoderBoardDriver
from core.drivers.errors import DeviceError
from core.drivers.hokuyo import HokuyoLaser
from core.drivers.kinect import KinectDriver
from core.drivers.mti import MtiDriver, MtiError
from core.drivers.stargazer import StarGazerDriver
from core.upper_body import UpperBodyTracker

DEVICE_ERRORS = (DeviceError, OSError)  # OSError: the port's (pyserial's SerialException is one)


@dataclass(frozen=True)
class Ready:
    """The device is configured; `facts` says what it is."""

    stream: str
    facts: dict[str, Any]


@dataclass(frozen=True)
class Samples:
    stream: str
    samples: list[tuple[float, Any]]  # (device time, sample)


@dataclass(frozen=True)
class Failed:
    """A read failed (the device's error, named); the reader tries again after its retry time."""

    stream: str
    error: str


@dataclass(frozen=True)
class Fatal:
    """The device could not be configured (the device's error, named); the reader has ended."""

    stream: str
    error: str


@dataclass(frozen=True)
class Crashed:
    """The reader raised what no device raises (a programming error); it has ended."""

    stream: str
    error: Exception


Report = Ready | Samples | Failed | Fatal | Crashed


def _named(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


class Reader(threading.Thread):
    """`setup()` configures the device and returns its facts; `poll()` returns [(device time, sample)]."""

    def __init__(self, stream: str, out: queue.Queue[Report], stop: threading.Event,
                 setup: Callable[[], dict[str, Any]], poll: Callable[[], list[tuple[float, Any]]],
                 counters: Callable[[], dict[str, Any]], retry: float,
                 close: Callable[[], None] | None = None) -> None:
        """`close`: what the app calls once the thread has ended (the Kinect's OpenNI2 device, opened in
        the thread by `setup`)."""
        super().__init__(name=f"reader-{stream}", daemon=True)
        self.stream = stream
        self.out = out
        self.stop_event = stop
        self.setup = setup
        self.poll = poll
        self.counters = counters
        self.retry = retry
        self.close = close

    def run(self) -> None:
        try:
            facts = self.setup()
        except DEVICE_ERRORS as exc:
            self.out.put(Fatal(self.stream, _named(exc)))
            return
        except Exception as exc:  # not the device's: the main thread raises it (core.__main__ stops safely)
            self.out.put(Crashed(self.stream, exc))
            return
        self.out.put(Ready(self.stream, facts))
        while not self.stop_event.is_set():
            try:
                samples = self.poll()
            except DEVICE_ERRORS as exc:
                self.out.put(Failed(self.stream, _named(exc)))
                self.stop_event.wait(self.retry)
                continue
            except Exception as exc:  # as in setup: no retry loop around a programming error
                self.out.put(Crashed(self.stream, exc))
                return
            if samples:
                self.out.put(Samples(self.stream, samples))


def stats_of(*objects: Any) -> dict[str, Any]:
    """Counters of a driver and its decoder, as plain data for telemetry."""
    out: dict[str, Any] = {}
    for o in objects:
        out.update(dataclasses.asdict(o))
    return out


def _failing_loudly(read: Callable[[], list[Any]], stats: Any) -> Callable[[], list[Any]]:
    """The MTi and board drivers count a failed port read and return nothing at once; raised here, so
    the reader reports it and waits before trying again instead of spinning on a dead port."""
    def poll() -> list[Any]:
        before = stats.port_errors
        samples = read()
        if stats.port_errors != before:
            raise OSError("the port failed (device unplugged or its line closed)")
        return samples
    return poll


def mti_reader(d: MtiDriver, model: str, out: queue.Queue[Report], stop: threading.Event) -> Reader:
    def setup() -> dict[str, Any]:
        info = d.configure()
        if (model == "mti-300") != info.mtdata2:
            raise MtiError(f"configured as {model}, but the device {info.product_code} is "
                               f"{'an MTData2' if info.mtdata2 else 'a first-generation'} MTi")
        return {"product": info.product_code, "device_id": f"{info.device_id:08X}",
                "firmware": list(info.firmware), "rate_hz": info.rate_hz}

    read = _failing_loudly(d.read, d.stats)

    def poll() -> list[tuple[float, Any]]:
        return [(s.t, s) for s in read() if s.acc is not None and s.gyr is not None]

    return Reader("imu", out, stop, setup, poll, lambda: stats_of(d.stats, d.decoder.stats), 0.05)


def encoder_reader(d: EncoderBoardDriver, out: queue.Queue[Report], stop: threading.Event) -> Reader:
    def setup() -> dict[str, Any]:
        ident = d.configure()
        return {"serial": ident.serial, "firmware": list(ident.firmware), "rate_hz": d.rate_hz}

    read = _failing_loudly(d.read, d.stats)
    return Reader("encoders", out, stop, setup, lambda: [(s.t, s) for s in read()],
                  lambda: stats_of(d.stats, d.decoder.stats), 0.05)


def laser_reader(d: HokuyoLaser, out: queue.Queue[Report], stop: threading.Event) -> Reader:
    def setup() -> dict[str, Any]:
        m = d.start()
        return {"steps": [m.start, m.end], "period_ms": d.period_ms}

    return Reader("laser", out, stop, setup, lambda: [(s.t, s) for s in d.poll()],
                  lambda: stats_of(d.stats, d.decoder.stats), 0.05)


def stargazer_reader(d: StarGazerDriver, out: queue.Queue[Report], stop: threading.Event) -> Reader:
    def setup() -> dict[str, Any]:
        d.start()
        return {"landmarks": len(d.landmarks.landmarks)}

    return Reader("stargazer", out, stop, setup, lambda: [(f.t, f) for f in d.poll()],
                  lambda: stats_of(d.stats, d.decoder.stats), 0.05)


def kinect_reader(open_driver: Callable[[], KinectDriver], rotation: Any, translation: Any, floor_z: float,
                  out: queue.Queue[Report], stop: threading.Event) -> Reader:
    """The tracker runs here, on every frame as it arrives (it keeps state only from frame to frame, so
    the result does not depend on when the main thread looks); the main thread gets the UpperBody."""
    held: dict[str, Any] = {}

    def setup() -> dict[str, Any]:
        d = held["driver"] = open_driver()
        held["tracker"] = UpperBodyTracker(rotation, translation, d.fov, floor_z)
        mode = d.stream.get_video_mode()
        return {"mode": f"{mode.resolutionX}x{mode.resolutionY}", "fov": list(d.fov)}

    def poll() -> list[tuple[float, Any]]:
        frame = held["driver"].read(timeout=0.1)
        if frame is None:
            return []
        body = held["tracker"].track(frame.depth, frame.timestamp_us)  # the driver turned cropping off
        return [(frame.timestamp_us * 1e-6, body)]

    def counters() -> dict[str, Any]:
        d = held.get("driver")
        return {} if d is None else {"gaps": d.gaps, "gap_frames": d.gap_frames, "last_index": d.last_index}

    def close() -> None:
        if "driver" in held:
            held.pop("driver").close()

    return Reader("kinect", out, stop, setup, poll, counters, 0.1, close)
