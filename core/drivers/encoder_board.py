"""Host driver for the MAE2 capture board: pulse widths -> 12-bit positions -> joint angles.

`configure()` identifies the board (protocol version, channel count) and sets the sample rate.
`read()` never raises: it resynchronises, timestamps each sample with the board clock, counts sequence
gaps, flags invalid and stale channels, and turns the press counters into button edges that survive
lost frames.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from core.description import DhJoint, wrap_pi
from core.drivers.errors import DeviceError
from core.drivers.serialport import SerialLike, discard_input, open_port, read_some
from core.drivers.unwrap import Unwrap
from core.protocols import encoder_board as eb

RESOLUTION = 4096
JUMP_S = 60.0  # a longer step of the board's sequence or clock is a restart, not lost frames (CRC-checked)
COUNT = 2.0 * math.pi / RESOLUTION  # rad


def position_from_pwm(t_on: float, t_off: float) -> int:
    """The MAE3/AS5145 12-bit decode: x = t_on*4098/(t_on+t_off) - 1; x <= 4094 is the position,
    x = 4096 (t_off of one clock) means 4095. Rounded to the nearest count; 4095 itself is never sent,
    so anything above 4094.5 is read as 4095."""
    p = round(t_on * 4098.0 / (t_on + t_off) - 1.0)
    return RESOLUTION - 1 if p >= RESOLUTION else (p if p > 0 else 0)


def raw_angle(p: int) -> float:
    """Shaft angle (rad) of position p: the centre of its count, since the encoder truncates."""
    return (p + 0.5) * COUNT


class BoardError(DeviceError):
    """The board refused the configuration or is not one this driver speaks to (configure() only)."""


@dataclass(frozen=True)
class EncoderSample:
    t: float  # board time (s) since its power-up
    seq: int  # unwrapped sequence number
    position: tuple[int | None, ...]  # 0..4095, None where the channel is invalid
    theta: tuple[float, ...]  # joint angles (rad) from the robot description; NaN where not usable
    ok: tuple[bool, ...]  # valid and fresh
    stale: tuple[bool, ...]  # valid but older than the driver's limit
    start: bool
    trim: bool
    start_presses: int  # presses since the previous sample (the board counts them, mod 16)
    trim_presses: int


@dataclass
class BoardStats:
    samples: int = 0
    gaps: int = 0
    missed: int = 0
    jumps: int = 0  # samples dropped because their sequence number or time jumped (see JUMP_S)
    invalid: list[int] = field(default_factory=lambda: [0] * eb.CHANNELS)  # per channel
    stale: list[int] = field(default_factory=lambda: [0] * eb.CHANNELS)
    malformed: int = 0
    unknown_version: int = 0
    unexpected: int = 0
    rejected: int = 0  # commands the board answered with a non-OK status
    port_errors: int = 0
    stale_bytes: int = 0  # input discarded before configuring


class EncoderBoardDriver:
    def __init__(self, port: SerialLike, joints: Sequence[DhJoint], *, rate_hz: int = eb.DEFAULT_RATE,
                 stale_after: float = 0.010, idle_reads: int = 20) -> None:
        """`stale_after` (s): a channel whose last complete PWM period is older is flagged stale (the
        MAE2 period is 3.7-4.6 ms, so 10 ms means at least one period was lost)."""
        if len(joints) != eb.CHANNELS:
            raise ValueError(f"the board reads {eb.CHANNELS} encoders, {len(joints)} joints given")
        self.port = port
        self.joints = tuple(joints)
        self._zero = [(j.zero_offset, j.direction) for j in self.joints]
        self.rate_hz = rate_hz
        self.stale_ticks = stale_after / eb.AGE_UNIT
        self.idle_reads = idle_reads
        self.decoder = eb.FrameDecoder()
        self.stats = BoardStats()
        self.identity: eb.Identity | None = None
        self._seq = Unwrap(16, round(JUMP_S * max(eb.RATE_RANGE)))
        self._time = Unwrap(32, round(JUMP_S * 1e6))  # us
        self._presses: int | None = None

    @classmethod
    def open(cls, url: str, joints: Sequence[DhJoint], baudrate: int = eb.BAUDRATE,
             **kw: float) -> EncoderBoardDriver:
        return cls(open_port(url, baudrate, key="encoders.port"), joints, **kw)  # type: ignore[arg-type]

    def close(self) -> None:
        self.port.close()

    def _await(self, request: bytes, want: int) -> eb.Frame:
        self.port.write(request)
        idle = 0
        while idle < self.idle_reads:
            chunk = read_some(self.port) or b""
            idle = 0 if chunk else idle + 1
            for frame in self.decoder.feed(chunk):
                if frame.type == want and frame.version == eb.VERSION:
                    return frame
        raise BoardError(f"no answer of type {want:#04x} from the encoder board")

    def configure(self) -> eb.Identity:
        # what piled up while nobody read (a full buffer cuts frames) is not this configuration's business
        self.stats.stale_bytes += discard_input(self.port)
        try:
            ident = eb.decode_identity(self._await(eb.encode_identify(), eb.Type.IDENTITY).payload)
            if ident.protocol != eb.VERSION or ident.channels != eb.CHANNELS:
                raise BoardError(f"board speaks protocol {ident.protocol} with {ident.channels} channels; "
                                 f"this driver needs protocol {eb.VERSION} with {eb.CHANNELS}")
            reply = eb.decode_reply(self._await(eb.encode_set_rate(self.rate_hz), eb.Type.REPLY).payload)
        except eb.ProtocolError as exc:
            raise BoardError(str(exc)) from exc
        if reply.command != eb.Type.SET_RATE or reply.status != eb.Status.OK:
            raise BoardError(f"SET_RATE {self.rate_hz} Hz refused with status {reply.status}")
        self.identity = ident
        self._seq.forget()
        self._time.forget()
        self._presses = None
        return ident

    def read(self) -> list[EncoderSample]:
        chunk = read_some(self.port)
        if chunk is None:
            self.stats.port_errors += 1
            return []
        return self.feed(chunk)

    def feed(self, chunk: bytes) -> list[EncoderSample]:
        out = []
        for frame in self.decoder.feed(chunk):
            if frame.version != eb.VERSION:
                self.stats.unknown_version += 1
            elif frame.type == eb.Type.SAMPLE:
                try:
                    sample = self._convert(eb.decode_sample(frame.payload))
                except eb.ProtocolError:
                    self.stats.malformed += 1
                    continue
                if sample is not None:
                    out.append(sample)
            elif frame.type == eb.Type.REPLY and frame.payload[1:2] != b"\0":
                self.stats.rejected += 1
            else:
                self.stats.unexpected += 1
        self.stats.samples += len(out)
        return out

    def _unwrap(self, s: eb.Sample) -> tuple[int, float] | None:
        seq = self._seq(s.seq)
        board_us = self._time(s.timestamp_us, resume=round(1e6 / self.rate_hz))
        if seq is None or board_us is None:  # a board that restarted: both jump
            self.stats.jumps += 1
            return None
        if seq[1] > 1:
            self.stats.gaps += 1
            self.stats.missed += seq[1] - 1
        return seq[0], board_us[0] * 1e-6

    def _convert(self, s: eb.Sample) -> EncoderSample | None:
        unwrapped = self._unwrap(s)
        if unwrapped is None:
            return None
        seq, t = unwrapped
        valid, limit, nan = s.valid, self.stale_ticks, math.nan
        position: list[int | None] = [None] * eb.CHANNELS
        theta = [nan] * eb.CHANNELS
        ok = [False] * eb.CHANNELS
        stale = [False] * eb.CHANNELS
        for i, (on, off, age, (zero, d)) in enumerate(zip(s.t_on, s.t_off, s.age, self._zero, strict=True)):
            if not (valid >> i & 1 and on + off):
                self.stats.invalid[i] += 1
                continue
            p = position[i] = position_from_pwm(on, off)
            if age > limit:
                stale[i] = True
                self.stats.stale[i] += 1
                continue
            ok[i] = True
            theta[i] = wrap_pi(d * ((p + 0.5) * COUNT - zero))  # theta_from_raw(raw_angle(p)), inlined
        prev, self._presses = self._presses, s.presses
        starts = 0 if prev is None else (s.presses - prev) & 0xF
        trims = 0 if prev is None else ((s.presses >> 4) - (prev >> 4)) & 0xF
        return EncoderSample(t, seq, tuple(position), tuple(theta), tuple(ok), tuple(stale),
                             bool(s.buttons & eb.Button.START), bool(s.buttons & eb.Button.TRIM),
                             starts, trims)
