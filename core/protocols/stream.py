"""Conventions shared by every streaming decoder: feed bytes, get frames, count what was dropped.

Every decoder states two figures, which tests/test_stream_decoders.py checks for each one:
- `MAX_PENDING`: the most bytes it ever holds back (its longest frame); older bytes cannot belong to a
  frame still arriving, so `feed` drops them (counted as `overflow`).
- `RESYNC`: after any garbage, every frame that starts this many bytes or more after the garbage's end
  is decoded (the garbage may fake a frame start whose length swallows the bytes that follow).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar, Generic, TypeVar

T = TypeVar("T")


@dataclass
class DecodeStats:
    """What a decoder saw. Every byte fed ends up in exactly one frame (`frame_bytes`), in
    `dropped_bytes`, or pending."""

    bytes_in: int = 0
    frames: int = 0
    frame_bytes: int = 0  # bytes of the frames decoded
    dropped_bytes: int = 0  # bytes skipped while hunting for a frame start (garbage, broken frames)
    bad_checksum: int = 0  # frames whose checksum/CRC failed
    malformed: int = 0  # frames with a valid envelope but contents that do not parse
    other: dict[str, int] = field(default_factory=dict)  # codec-specific counters

    def count(self, name: str, n: int = 1) -> None:
        self.other[name] = self.other.get(name, 0) + n


class StreamDecoder(ABC, Generic[T]):
    """Incremental decoder. `feed` never raises on bad input: it resynchronises and counts."""

    MAX_PENDING: ClassVar[int]  # bytes; see the module's docstring
    RESYNC: ClassVar[int]  # bytes

    def __init_subclass__(cls, **kwargs: object) -> None:
        super().__init_subclass__(**kwargs)
        missing = [name for name in ("MAX_PENDING", "RESYNC") if not hasattr(cls, name)]
        if missing:  # at import, not at the first feed
            raise TypeError(f"{cls.__name__} must state {' and '.join(missing)}")

    def __init__(self) -> None:
        self.stats = DecodeStats()
        self._buf = bytearray()

    @property
    def pending(self) -> int:
        """Bytes held back waiting for the rest of a frame."""
        return len(self._buf)

    def feed(self, data: bytes) -> list[T]:
        self.stats.bytes_in += len(data)
        self._buf += data
        out = self._decode(self._buf)
        excess = len(self._buf) - self.MAX_PENDING
        if excess > 0:  # no frame is this long: the oldest bytes are garbage
            self._drop(self._buf, excess)
            self.stats.count("overflow")
            out += self._decode(self._buf)
        self.stats.frames += len(out)
        return out

    def discard(self) -> int:
        """Drop the pending bytes (a receiver's half frame that timed out); returns how many."""
        n = len(self._buf)
        if n:
            self._drop(self._buf, n)
            self.stats.count("timed_out")
        return n

    @abstractmethod
    def _decode(self, buf: bytearray) -> list[T]:
        """Consume whole frames (and garbage) from the front of `buf` in place; leave a partial tail."""

    def _drop(self, buf: bytearray, n: int) -> None:
        del buf[:n]
        self.stats.dropped_bytes += n

    def _take(self, buf: bytearray, n: int) -> None:
        """Consume a frame's `n` bytes."""
        del buf[:n]
        self.stats.frame_bytes += n
