"""The Kinect depth source: an OpenNI2 device opened by URI (a real Kinect, or the emulated emu://kinect)
or an ONI recording, both through the real libOpenNI2, giving timestamped depth frames.

It configures what it relies on (video mode, mirroring off, cropping off) rather than trusting a
device's defaults, takes time from the frames' own µs timestamps, and counts frame-index gaps.
"""

from __future__ import annotations

import ctypes
import re
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core.config import Section
from core.drivers.errors import DeviceError
from core.protocols import oni

DEFAULT_OPENNI2 = "/usr/lib/x86_64-linux-gnu"  # Debian's libopenni2-0
PIXEL_FORMAT_DEPTH_1_MM = 100


class KinectError(DeviceError, OSError):
    """The depth source could not be opened or configured; says which configuration key and why."""


@dataclass(frozen=True)
class KinectConfig:
    source: str  # an OpenNI2 device URI ("emu://kinect", a Kinect's USB URI), or the path of an .oni file
    openni2: str  # folder holding libOpenNI2.so (its OpenNI2/Drivers/ holds the drivers it loads)
    width: int
    height: int
    file: str = "<defaults>"

    @classmethod
    def from_section(cls, sec: Section) -> KinectConfig:
        """Keys: source, openni2 (default Debian's folder), mode ("320x240" or "640x480")."""
        source = sec.text("source")
        openni2 = sec.text("openni2", DEFAULT_OPENNI2)
        mode = sec.text("mode", "320x240", choices=("320x240", "640x480"))
        sec.finish()
        w, h = (int(v) for v in mode.split("x"))
        return cls(source, openni2, w, h, sec.file)

    @property
    def is_file(self) -> bool:
        return re.match(r"^[a-z][a-z0-9+.-]*://", self.source) is None


@dataclass(frozen=True)
class DepthFrame:
    index: int  # the device's frame index (the Recorder's 1..N in a file)
    timestamp_us: int  # device clock, µs
    depth: NDArray[np.uint16]  # (height, width) millimetres along the optical axis, 0 = no reading
    stride: int  # bytes per row as the library reported it
    crop_origin: tuple[int, int] | None  # (x, y) of a cropping window, or None

    @property
    def width(self) -> int:
        return int(self.depth.shape[1])

    @property
    def height(self) -> int:
        return int(self.depth.shape[0])


def _openni2() -> Any:
    from openni import openni2  # the binding loads libOpenNI2 only at initialize()

    return openni2


def initialize(folder: str, key: str = "openni2") -> Any:
    """Load libOpenNI2 from `folder` once per process (the library is process-global), first on the main
    thread: a thread's first call into libOpenNI2 probes every thread that called before with
    pthread_kill(id, 0), which reads an ended thread's freed descriptor (SIGSEGV inside glibc with all
    signals blocked, so not even faulthandler can report it). The main thread, entering first, is never
    such a newcomer later; a device thread entering while every earlier caller still lives is safe."""
    openni2 = _openni2()
    if not openni2.is_initialized() and threading.current_thread() is not threading.main_thread():
        raise KinectError(f"{key} = {folder!r}: load OpenNI2 on the main thread first "
                          f"(core.drivers.kinect.initialize), not on {threading.current_thread().name}")
    if openni2.is_initialized():
        loaded = openni2.loaded_dll_directory
        if loaded is not None and Path(loaded) != Path(folder).resolve() and Path(loaded) != Path(folder):
            raise KinectError(f"{key} = {folder!r}: OpenNI2 is already loaded from {loaded}")
        return openni2
    try:
        openni2.initialize(str(folder))
    except Exception as exc:  # the binding raises its own InitializationError with the reasons
        raise KinectError(f"{key} = {folder!r}: cannot load OpenNI2: {exc}") from exc
    return openni2


class KinectDriver:
    """One depth stream of one opened device or file."""

    def __init__(self, device: Any, stream: Any, openni2: Any) -> None:
        self._device = device
        self._stream = stream
        self._openni2 = openni2
        self.last_index: int | None = None
        self.gaps = 0  # frames skipped according to the frame index
        self.gap_frames = 0

    @classmethod
    def open(cls, config: KinectConfig) -> KinectDriver:
        openni2 = initialize(config.openni2)
        where = f"{config.file}: source = {config.source!r}"
        try:
            device = openni2.Device.open_file(config.source.encode()) if config.is_file else \
                openni2.Device(config.source.encode())
            stream = device.create_depth_stream()
        except Exception as exc:  # OpenNIError carries the library's own error text
            raise KinectError(f"{where}: cannot open: {exc}") from exc
        if config.is_file:
            device.playback.set_speed(-1.0)  # a frame per read, none skipped, whatever the reader's pace
            # Repeat on, though read() stops after the last frame: at the end of a non-repeating file the
            # player's thread spins over its stream list, and closing the device then crashes
            # (use after free in OniFile, measured); repeating, it waits for the next read instead.
            device.playback.set_repeat_enabled(True)
        else:
            try:
                stream.set_video_mode(openni2.VideoMode(pixelFormat=PIXEL_FORMAT_DEPTH_1_MM,
                                                        resolutionX=config.width, resolutionY=config.height,
                                                        fps=30))
                stream.set_mirroring_enabled(False)  # the optical frame convention is unmirrored
                if stream.is_cropping_supported():
                    stream.reset_cropping()
            except Exception as exc:
                raise KinectError(f"{where}: cannot set {config.width}x{config.height}@30 DEPTH_1_MM, "
                                  f"unmirrored: {exc}") from exc
        mode = stream.get_video_mode()
        if mode.pixelFormat != PIXEL_FORMAT_DEPTH_1_MM:
            raise KinectError(f"{where}: pixel format {mode.pixelFormat}, expected DEPTH_1_MM (100)")
        try:
            stream.start()
        except Exception as exc:
            raise KinectError(f"{where}: cannot start the depth stream: {exc}") from exc
        return cls(device, stream, openni2)

    @property
    def stream(self) -> Any:
        """The OpenNI2 VideoStream (to attach a Recorder or convert coordinates)."""
        return self._stream

    @property
    def fov(self) -> tuple[float, float]:
        """(horizontal, vertical) field of view in radians, as the device reports it."""
        return float(self._stream.get_horizontal_fov()), float(self._stream.get_vertical_fov())

    @property
    def frames_in_file(self) -> int | None:
        if self._device.playback is None:
            return None
        return int(self._device.playback.get_number_of_frames(self._stream))

    def read(self, timeout: float = 1.0) -> DepthFrame | None:
        """The next frame, or None if none came within `timeout` seconds (or a file has ended)."""
        if self._device.playback is not None:
            n = self.frames_in_file
            if self.last_index is not None and n is not None and self.last_index >= n:
                return None
        ready = self._openni2.wait_for_any_stream([self._stream], timeout)
        if ready is None:
            return None
        frame = self._stream.read_frame()
        try:
            w, h, stride = int(frame.width), int(frame.height), int(frame.stride)
            raw = (ctypes.c_uint8 * int(frame.dataSize)).from_address(frame.data)
            rows = np.frombuffer(memoryview(raw), dtype=np.uint8).reshape(h, stride)
            depth = rows[:, : 2 * w].copy().view("<u2").reshape(h, w)
            crop = (int(frame.cropOriginX), int(frame.cropOriginY)) if frame.croppingEnabled else None
            out = DepthFrame(int(frame.frameIndex), int(frame.timestamp), depth, stride, crop)
        finally:
            frame.close()
        if self.last_index is not None and out.index > self.last_index + 1:
            self.gaps += 1
            self.gap_frames += out.index - self.last_index - 1
        self.last_index = out.index
        return out

    def record(self, path: str | Path) -> Recording:
        """Start recording this stream with OpenNI2's own Recorder (ONI, depth in 16zT)."""
        return Recording(self._openni2, self._stream, Path(path))

    def close(self) -> None:
        self._stream.stop()
        self._stream.close()
        self._device.close()

    def __enter__(self) -> KinectDriver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Recording:
    """An ONI file being written by the library's Recorder; `stop()` finishes it."""

    def __init__(self, openni2: Any, stream: Any, path: Path) -> None:
        self.path = path
        try:
            self._recorder = openni2.Recorder(str(path).encode())
            self._recorder.attach(stream)
            self._recorder.start()
        except Exception as exc:
            raise KinectError(f"cannot record to {path}: {exc}") from exc

    def stop(self, frames: int | None = None, timeout: float = 2.0) -> None:
        """Stop and close the file (the library writes the seek table then), and cut off the zero padding
        the Linux library leaves after the End record (its truncate doubles every file's length).

        The Recorder writes from its own thread and drops what is still queued when stopped: given the
        number of `frames` the stream delivered, wait (up to `timeout` s) until they are all in the file.
        """
        # wall clock only as a timeout: it bounds the wait for the library's writer thread at close; no
        # sample's time comes from it
        deadline = time.monotonic() + timeout
        while frames is not None and time.monotonic() < deadline:
            if _frames_in(self.path.read_bytes(), partial=True) >= frames:
                break
            time.sleep(0.005)
        self._recorder.stop()
        self._recorder.close()
        data = self.path.read_bytes()
        end = oni.end_offset(data)
        if end < len(data):
            with self.path.open("r+b") as fh:
                fh.truncate(end)
        written = _frames_in(data)
        if frames is not None and written != frames:
            raise KinectError(f"{self.path}: the Recorder wrote {written} of {frames} frames")


def _frames_in(data: bytes, partial: bool = False) -> int:
    return sum(r.type == oni.NEW_DATA for r in oni.records(data, partial=partial))
