"""Conventions shared by every streaming decoder: feed bytes, get frames, count what was dropped."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Generic, TypeVar

T = TypeVar("T")


@dataclass
class DecodeStats:
    """What a decoder saw. Every byte fed ends up in exactly one frame, in `dropped_bytes`, or pending."""

    bytes_in: int = 0
    frames: int = 0
    dropped_bytes: int = 0  # bytes skipped while hunting for a frame start (garbage, broken frames)
    bad_checksum: int = 0  # frames whose checksum/CRC failed
    malformed: int = 0  # frames with a valid envelope but contents that do not parse
    other: dict[str, int] = field(default_factory=dict)  # codec-specific counters

    def count(self, name: str, n: int = 1) -> None:
        self.other[name] = self.other.get(name, 0) + n


class StreamDecoder(ABC, Generic[T]):
    """Incremental decoder. `feed` never raises on bad input: it resynchronises and counts."""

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
        self.stats.frames += len(out)
        return out

    @abstractmethod
    def _decode(self, buf: bytearray) -> list[T]:
        """Consume whole frames (and garbage) from the front of `buf` in place; leave a partial tail."""

    def _drop(self, buf: bytearray, n: int) -> None:
        del buf[:n]
        self.stats.dropped_bytes += n
