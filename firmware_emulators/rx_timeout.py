"""A device's receiver: a stream decoder whose half frame times out, on the device's own clock.

A UART receiver that waited for ever on a frame's announced length would take the host's next
requests as that frame's payload. Real firmware drops a frame whose bytes stop coming; the emulator
does the same with the time `step(t, ...)` gives it, never a clock of its own.
"""

from __future__ import annotations

from typing import Generic, TypeVar

from core.protocols.stream import DecodeStats, StreamDecoder

T = TypeVar("T")

# s of silence after which a half frame is dropped (UNVERIFIED for the bought sensors: their manuals
# give none): well over any gap between the bytes of one request on a loaded machine, since a host
# writes a request at once and the harness may deliver it in pieces a step apart.
HALF_FRAME_TIMEOUT = 0.25


class TimedReceiver(Generic[T]):
    """Feeds `decoder`; bytes that arrive more than `timeout` s after the previous ones first discard
    any half frame still pending (counted as the decoder's `timed_out`)."""

    def __init__(self, decoder: StreamDecoder[T], timeout: float = HALF_FRAME_TIMEOUT) -> None:
        self.decoder = decoder
        self.timeout = timeout
        self._last: float | None = None  # device time of the last bytes received

    @property
    def stats(self) -> DecodeStats:
        return self.decoder.stats

    def feed(self, t: float, data: bytes) -> list[T]:
        """The frames completed by `data`, which arrived by device time `t`."""
        if not data:
            return []
        if self._last is not None and t - self._last > self.timeout:
            self.decoder.discard()
        self._last = t
        return self.decoder.feed(data)
