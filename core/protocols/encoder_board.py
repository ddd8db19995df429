"""Our MAE2 capture board's serial protocol, version 1 (docs/protocols/encoder-board.md).

Frame: A5 5A | version u8 | type u8 | length u8 | payload | CRC-16/CCITT-FALSE (little-endian) over
version..payload. Multi-byte fields are little-endian (the board is a little-endian MCU). A receiver of
version 1 reads the fields it knows and ignores payload bytes beyond them (later minor additions).
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass

from core.protocols.stream import StreamDecoder

SYNC = b"\xa5\x5a"
VERSION = 1
CHANNELS = 8
TIMER_HZ = 10_000_000  # capture timer: 0.1 us ticks; a u16 holds 6.55 ms > the slowest MAE2 period
AGE_UNIT = 100e-6  # s per age count; 255 means 25.5 ms or more
AGE_MAX = 255
DEFAULT_RATE = 250
RATE_RANGE = range(10, 501)  # Hz accepted by SET_RATE
BAUDRATE = 460800
HEADER = 5  # sync, version, type, length
OVERHEAD = HEADER + 2  # + CRC


class Type:
    SAMPLE = 0x01  # board -> host, at the sample rate
    IDENTITY = 0x02  # board -> host, answer to IDENTIFY
    REPLY = 0x03  # board -> host: status of a command
    IDENTIFY = 0x10  # host -> board
    SET_RATE = 0x11  # host -> board: u16 Hz


class Status:
    OK = 0
    UNKNOWN_COMMAND = 1
    BAD_PARAMETER = 2
    BAD_LENGTH = 3


class Button:
    START = 0x01
    TRIM = 0x02


def crc16(data: bytes | bytearray | memoryview) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor); '123456789' -> 0x29B1."""
    return binascii.crc_hqx(data, 0xFFFF)


@dataclass(frozen=True)
class Frame:
    version: int
    type: int
    payload: bytes


def encode_frame(type_: int, payload: bytes = b"", version: int = VERSION) -> bytes:
    if len(payload) > 255:
        raise ValueError(f"payload of {len(payload)} bytes exceeds 255")
    body = bytes((version, type_, len(payload))) + payload
    return SYNC + body + struct.pack("<H", crc16(body))


MAX_FRAME = OVERHEAD + 255


def _whole(buf: bytearray, at: int) -> int:
    """Bytes of the frame whose sync is at `at` if it is all here and its CRC holds, else 0."""
    if len(buf) - at < HEADER:
        return 0
    size = OVERHEAD + buf[at + 4]
    end = at + size
    if len(buf) < end:
        return 0
    with memoryview(buf) as view:
        return size if crc16(view[at + 2:end - 2]) == buf[end - 2] | (buf[end - 1] << 8) else 0


class FrameDecoder(StreamDecoder[Frame]):
    """Frames of any version (the envelope and CRC never change); a bad CRC costs the sync byte.

    A length is trusted only once the CRC confirms it: while a frame is incomplete, a whole valid frame
    after its sync shows that the header was noise. Holds at most MAX_PENDING = 262 bytes (the longest
    frame); RESYNC = 262: a false header whose CRC happens to match swallows at most one longest frame."""

    MAX_PENDING = MAX_FRAME
    RESYNC = MAX_FRAME

    def _decode(self, buf: bytearray) -> list[Frame]:
        out: list[Frame] = []
        while True:
            start = buf.find(SYNC)
            if start < 0:
                keep = 1 if buf[-1:] == SYNC[:1] else 0  # a sync split across reads
                self._drop(buf, len(buf) - keep)
                return out
            if start:
                self._drop(buf, start)
            if len(buf) < HEADER or len(buf) < OVERHEAD + buf[4]:
                if buf.find(SYNC, 1) > 0 and self._false_header(buf):  # the find: no call if no candidate
                    continue
                return out
            end = OVERHEAD + buf[4]  # _whole's check, inline: this is the hot loop
            view = memoryview(buf)
            if crc16(view[2:end - 2]) != buf[end - 2] | (buf[end - 1] << 8):
                view.release()
                self.stats.bad_checksum += 1
                self._drop(buf, 1)
                continue
            view.release()
            out.append(Frame(buf[2], buf[3], bytes(buf[HEADER:end - 2])))
            del buf[:end]  # _take, inline
            self.stats.frame_bytes += end

    def _false_header(self, buf: bytearray) -> bool:
        """Drop the sync of an incomplete frame if a whole valid frame follows it."""
        at = buf.find(SYNC, 1)
        while at > 0:
            if _whole(buf, at):
                self.stats.count("false_header")
                self._drop(buf, 1)
                return True
            at = buf.find(SYNC, at + 1)
        return False


class ProtocolError(ValueError):
    """A frame with a valid envelope whose contents this version cannot read."""


# ---------------------------------------------------------------------------------------- SAMPLE

_SAMPLE_HEAD = struct.Struct("<HIBBB")
_PULSES = struct.Struct("<" + "HH" * CHANNELS)
SAMPLE_SIZE = _SAMPLE_HEAD.size + _PULSES.size + CHANNELS  # 49


@dataclass(frozen=True)
class Sample:
    seq: int  # u16, +1 per frame
    timestamp_us: int  # u32 board clock
    buttons: int  # Button bits, debounced state
    presses: int  # low nibble: START presses mod 16, high nibble: TRIM presses mod 16
    valid: int  # bit i: channel i has a measurement
    t_on: tuple[int, ...]  # timer ticks
    t_off: tuple[int, ...]
    age: tuple[int, ...]  # AGE_UNIT counts since the channel's measurement completed


def encode_sample(s: Sample) -> bytes:
    pulses = [v for pair in zip(s.t_on, s.t_off, strict=True) for v in pair]
    payload = _SAMPLE_HEAD.pack(s.seq, s.timestamp_us, s.buttons, s.presses, s.valid) + _PULSES.pack(*pulses)
    return encode_frame(Type.SAMPLE, payload + bytes(s.age))


def decode_sample(payload: bytes) -> Sample:
    if len(payload) < SAMPLE_SIZE:
        raise ProtocolError(f"SAMPLE of {len(payload)} bytes, version 1 needs {SAMPLE_SIZE}")
    seq, ts, buttons, presses, valid = _SAMPLE_HEAD.unpack_from(payload)
    p = _PULSES.unpack_from(payload, _SAMPLE_HEAD.size)
    age_at = _SAMPLE_HEAD.size + _PULSES.size
    age = tuple(payload[age_at:age_at + CHANNELS])
    return Sample(seq, ts, buttons, presses, valid, p[0::2], p[1::2], age)


# -------------------------------------------------------------------------------------- IDENTITY

_IDENTITY = struct.Struct("<BBBBIBIHI")


@dataclass(frozen=True)
class Identity:
    protocol: int
    firmware: tuple[int, int, int]
    serial: int
    channels: int
    timer_hz: int
    rate_hz: int
    baudrate: int


def encode_identity(i: Identity) -> bytes:
    return encode_frame(Type.IDENTITY, _IDENTITY.pack(i.protocol, *i.firmware, i.serial, i.channels,
                                                      i.timer_hz, i.rate_hz, i.baudrate))


def decode_identity(payload: bytes) -> Identity:
    if len(payload) < _IDENTITY.size:
        raise ProtocolError(f"IDENTITY of {len(payload)} bytes, version 1 needs {_IDENTITY.size}")
    f = _IDENTITY.unpack_from(payload)
    return Identity(f[0], (f[1], f[2], f[3]), f[4], f[5], f[6], f[7], f[8])


# ---------------------------------------------------------------------------------- commands/replies

@dataclass(frozen=True)
class Reply:
    command: int  # the type of the command answered
    status: int


def encode_reply(r: Reply) -> bytes:
    return encode_frame(Type.REPLY, bytes((r.command, r.status)))


def decode_reply(payload: bytes) -> Reply:
    if len(payload) < 2:
        raise ProtocolError(f"REPLY of {len(payload)} bytes")
    return Reply(payload[0], payload[1])


def encode_identify() -> bytes:
    return encode_frame(Type.IDENTIFY)


def encode_set_rate(hz: int) -> bytes:
    return encode_frame(Type.SET_RATE, struct.pack("<H", hz))


def decode_set_rate(payload: bytes) -> int:
    if len(payload) != 2:
        raise ProtocolError(f"SET_RATE of {len(payload)} bytes")
    return int(struct.unpack("<H", payload)[0])


def frame_bytes(payload_size: int) -> int:
    return OVERHEAD + payload_size


def line_load(rate_hz: float, baudrate: int = BAUDRATE) -> float:
    """Share of an 8N1 line's capacity that the SAMPLE stream takes at `rate_hz`."""
    return rate_hz * frame_bytes(SAMPLE_SIZE) * 10 / baudrate
