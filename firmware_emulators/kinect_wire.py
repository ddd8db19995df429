"""The emulated Kinect's socket protocol between firmware_emulators/kinect.py and the OpenNI2 driver
plugin (openni2_driver/emu_kinect.cpp). Little-endian, two messages:

- mode, driver -> emulator, on connect and on every mode change: "EMUM" u32 width, u32 height, u32 fps
- frame, emulator -> driver: "EMUF" u32 width, u32 height, u32 frameIndex, u64 timestamp_us,
  then u16 depth_mm[width*height], row-major as the sensor sees it (the driver mirrors and crops).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from core.protocols.stream import StreamDecoder

MODE_MAGIC = b"EMUM"
FRAME_MAGIC = b"EMUF"
_MODE = struct.Struct("<4sIII")
_FRAME = struct.Struct("<4sIIIQ")
MAX_PIXELS = 640 * 480  # the driver refuses anything larger


@dataclass(frozen=True)
class Mode:
    width: int
    height: int
    fps: int


def encode_mode(mode: Mode) -> bytes:
    return _MODE.pack(MODE_MAGIC, mode.width, mode.height, mode.fps)


def encode_frame(index: int, timestamp_us: int, depth_mm: NDArray[np.uint16]) -> bytes:
    """One frame message; depth_mm is (height, width) of millimetres, 0 = no reading."""
    h, w = depth_mm.shape
    if not 0 < w * h <= MAX_PIXELS:
        raise ValueError(f"frame of {w}x{h} is outside the driver's 1..{MAX_PIXELS} pixels")
    return _FRAME.pack(FRAME_MAGIC, w, h, index, timestamp_us) + depth_mm.astype("<u2", copy=False).tobytes()


@dataclass(frozen=True)
class Frame:
    index: int
    timestamp_us: int
    depth_mm: NDArray[np.uint16]


def decode_frame(data: bytes) -> Frame:
    """One whole frame message (as encode_frame made it); ValueError if it is not one."""
    if len(data) < _FRAME.size:
        raise ValueError(f"a frame message is at least {_FRAME.size} bytes, got {len(data)}")
    magic, w, h, index, ts = _FRAME.unpack_from(data)
    if magic != FRAME_MAGIC or len(data) != _FRAME.size + 2 * w * h:
        raise ValueError(f"not a frame message: magic {magic!r}, {w}x{h}, {len(data)} bytes")
    depth = np.frombuffer(data, dtype="<u2", offset=_FRAME.size).reshape(h, w).astype(np.uint16)
    return Frame(index, ts, depth)


class ModeDecoder(StreamDecoder[Mode]):
    """The driver's mode messages, resynchronising on the magic after garbage. Holds at most one
    message's 16 bytes; RESYNC = 16 (garbage ending in the magic's first bytes runs into one message)."""

    MAX_PENDING = _MODE.size
    RESYNC = _MODE.size

    def _decode(self, buf: bytearray) -> list[Mode]:
        out = []
        while len(buf) >= _MODE.size:
            start = buf.find(MODE_MAGIC)
            if start < 0:
                self._drop(buf, len(buf) - len(MODE_MAGIC) + 1)
                break
            if start:
                self._drop(buf, start)
                continue
            _, w, h, fps = _MODE.unpack_from(buf)
            if not (0 < w * h <= MAX_PIXELS and fps > 0):
                self._drop(buf, _MODE.size)
                self.stats.malformed += 1
                continue
            self._take(buf, _MODE.size)
            out.append(Mode(w, h, fps))
        return out
