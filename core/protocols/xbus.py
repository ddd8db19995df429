"""Xsens Xbus: framing, message IDs, error and baud codes, and the configuration messages.

Pure codec (bytes <-> typed values). The data messages are in xbus_mtdata2 (MTData2) and xbus_mtdata
(the first generation's MTData). Facts from Xsens' low-level communication manuals and the MT0100P
manual; docs/protocols/xbus.md records the decisions on what they leave open.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum

from core.protocols.stream import StreamDecoder

PREAMBLE = 0xFA
BID_MASTER = 0xFF  # the only bus ID on a point-to-point serial line
EXT_LEN = 0xFF  # LEN byte announcing a 16-bit big-endian length
MAX_FRAME = 8192  # the manual's maximum message
MAX_DATA = MAX_FRAME - 7  # less the extended header and checksum
_START = bytes((PREAMBLE, BID_MASTER))


class Mid(IntEnum):
    REQ_DID = 0x00
    DEVICE_ID = 0x01
    PERIOD = 0x04  # legacy Req/SetPeriod; ack 0x05
    REQ_DATA_LENGTH = 0x0A
    DATA_LENGTH = 0x0B
    REQ_CONFIGURATION = 0x0C
    CONFIGURATION = 0x0D
    GOTO_MEASUREMENT = 0x10
    GOTO_MEASUREMENT_ACK = 0x11
    REQ_FW_REV = 0x12
    FIRMWARE_REV = 0x13
    BAUDRATE = 0x18  # Req/SetBaudrate; ack 0x19
    REQ_PRODUCT_CODE = 0x1C
    PRODUCT_CODE = 0x1D
    REQ_HARDWARE_VERSION = 0x1E
    HARDWARE_VERSION = 0x1F
    GOTO_CONFIG = 0x30
    GOTO_CONFIG_ACK = 0x31
    MTDATA = 0x32
    REQ_DATA = 0x34
    MTDATA2 = 0x36
    WAKEUP = 0x3E
    WAKEUP_ACK = 0x3F
    RESET = 0x40
    RESET_ACK = 0x41
    ERROR = 0x42
    OUTPUT_CONFIGURATION = 0xC0  # Req/SetOutputConfiguration; ack 0xC1
    OUTPUT_MODE = 0xD0  # legacy; ack 0xD1
    OUTPUT_SETTINGS = 0xD2  # legacy; ack 0xD3
    SKIP_FACTOR = 0xD4  # legacy; ack 0xD5


def ack_of(mid: int) -> int:
    """The MID of the reply to a Req/Set message."""
    return (mid + 1) & 0xFF


class ErrorCode(IntEnum):
    OK = 0
    INVALID_PERIOD = 3
    INVALID_MESSAGE = 4  # invalid or unimplemented message
    TIMER_OVERFLOW = 30
    INVALID_BAUDRATE = 32
    INVALID_PARAMETER = 33
    DEVICE_ERROR = 40
    DATA_OVERFLOW = 41
    BUFFER_OVERFLOW = 42


# Baud codes of Req/SetBaudrate. 921600 has two codes; the legacy 0x80 is the one host software sends.
BAUD_BY_CODE = {0x00: 460800, 0x01: 230400, 0x02: 115200, 0x03: 76800, 0x04: 57600, 0x05: 38400,
                0x06: 28800, 0x07: 19200, 0x08: 14400, 0x09: 9600, 0x0B: 4800, 0x0A: 921600,
                0x80: 921600, 0x0C: 2000000, 0x0D: 4000000}
CODE_BY_BAUD = {baud: code for code, baud in BAUD_BY_CODE.items() if code != 0x0A}


@dataclass(frozen=True)
class Message:
    mid: int
    data: bytes = b""
    bid: int = BID_MASTER


def checksum(body: bytes | bytearray | memoryview) -> int:
    """The byte that makes BID..CS sum to 0 mod 256."""
    return -sum(body) & 0xFF


def encode(msg: Message | int, data: bytes = b"") -> bytes:
    """One frame. `encode(Mid.GOTO_CONFIG)` == FA FF 30 00 D1."""
    if not isinstance(msg, Message):
        msg = Message(int(msg), data)
    n = len(msg.data)
    if n > MAX_DATA:
        raise ValueError(f"Xbus payload of {n} bytes exceeds {MAX_DATA}")
    length = bytes((n,)) if n < EXT_LEN else bytes((EXT_LEN, n >> 8, n & 0xFF))
    head = bytes((msg.bid, msg.mid)) + length
    body = head + msg.data
    return bytes((PREAMBLE,)) + body + bytes((checksum(body),))


def encode_error(code: int, extra: bytes = b"") -> bytes:
    return encode(Message(Mid.ERROR, bytes((code,)) + extra))


class XbusDecoder(StreamDecoder[Message]):
    """Frames from a byte stream. A bad checksum or an impossible length costs one byte (the false
    preamble) and the hunt resumes right after it, so a frame hidden behind garbage is still found.
    Only BID 0xFF starts a frame: on a serial line the device never uses another bus ID.

    A length is trusted only once the checksum confirms it: while a frame is incomplete, a whole
    checksum-valid frame after its preamble shows that the header was noise, so good frames are never
    held back behind a false length. Holds at most MAX_PENDING = 8192 bytes (the longest frame);
    RESYNC = 8192: a false header whose checksum happens to match swallows at most one longest frame."""

    MAX_PENDING = MAX_FRAME
    RESYNC = MAX_FRAME

    def _decode(self, buf: bytearray) -> list[Message]:
        out: list[Message] = []
        while True:
            start = buf.find(PREAMBLE)
            if start < 0:
                self._drop(buf, len(buf))
                return out
            if start:
                self._drop(buf, start)
            if len(buf) < 2:
                return out
            if buf[1] != BID_MASTER:
                self._drop(buf, 1)
                continue
            if len(buf) < 4:
                return out
            n = buf[3]
            head = 4
            if n == EXT_LEN:  # the header parse is _frame_size's, inline: this is the hot loop
                if len(buf) < 6:
                    return out
                n = (buf[4] << 8) | buf[5]
                head = 6
                if n > MAX_DATA:
                    self.stats.malformed += 1
                    self._drop(buf, 1)
                    continue
            end = head + n + 1
            if len(buf) < end:
                if buf.find(_START, 1) > 0 and _whole_frame_after(buf):  # the find: no call if no candidate
                    self.stats.count("false_header")
                    self._drop(buf, 1)
                    continue
                return out
            if sum(memoryview(buf)[1:end]) & 0xFF:
                self.stats.bad_checksum += 1
                self._drop(buf, 1)
                continue
            out.append(Message(buf[2], bytes(buf[head:end - 1]), buf[1]))
            del buf[:end]  # _take, inline
            self.stats.frame_bytes += end


def _frame_size(buf: bytearray, at: int) -> int:
    """Bytes of the frame whose preamble is at `at`: 0 if its header is not all here yet, -1 if it
    cannot be a frame (another bus ID, a length over the maximum)."""
    have = len(buf) - at
    if have < 2:
        return 0
    if buf[at + 1] != BID_MASTER:
        return -1
    if have < 4:
        return 0
    n = buf[at + 3]
    if n != EXT_LEN:
        return 5 + n
    if have < 6:
        return 0
    n = (buf[at + 4] << 8) | buf[at + 5]
    return 7 + n if n <= MAX_DATA else -1


def _whole_frame_after(buf: bytearray) -> bool:
    """Whether a complete, checksum-valid frame starts after the first byte of `buf`."""
    at = buf.find(_START, 1)
    while at > 0:
        size = _frame_size(buf, at)
        if 0 < size <= len(buf) - at and not sum(memoryview(buf)[at + 1:at + size]) & 0xFF:
            return True
        at = buf.find(_START, at + 1)
    return False


class XbusError(ValueError):
    """A message whose envelope is fine but whose contents do not parse."""


FREQ_MAX = 0xFFFF  # in an output configuration: on Set the item's maximum; in a reply, with every packet


def encode_output_configuration(config: Sequence[tuple[int, int]]) -> bytes:
    """Payload of SetOutputConfiguration: N x (XDI u16, frequency u16), N <= 32."""
    if len(config) > 32:
        raise ValueError("at most 32 output items")
    return b"".join(struct.pack(">HH", x, f) for x, f in config)


def decode_output_configuration(data: bytes) -> list[tuple[int, int]]:
    if len(data) % 4 or len(data) > 128:
        raise XbusError(f"output configuration of {len(data)} bytes")
    return [struct.unpack_from(">HH", data, i) for i in range(0, len(data), 4)]


# ------------------------------------------------------------------------------- Configuration (0x0D)

_CONFIG = struct.Struct(">IHHHHI8s8s64xHIHHI8x")  # 118 bytes for one device


@dataclass(frozen=True)
class Configuration:
    device_id: int
    period: int  # 1/115200 s
    skip_factor: int = 0
    syncin_mode: int = 0
    syncin_skip_factor: int = 0
    syncin_offset: int = 0
    date: bytes = b"\0" * 8
    time: bytes = b"\0" * 8
    num_devices: int = 1
    mtdata_length: int = 0
    output_mode: int = 0
    output_settings: int = 0


def encode_configuration(c: Configuration) -> bytes:
    return _CONFIG.pack(c.device_id, c.period, c.skip_factor, c.syncin_mode, c.syncin_skip_factor,
                        c.syncin_offset, c.date, c.time, c.num_devices, c.device_id, c.mtdata_length,
                        c.output_mode, c.output_settings)


def decode_configuration(data: bytes) -> Configuration:
    if len(data) != _CONFIG.size:
        raise XbusError(f"Configuration of {len(data)} bytes, expected {_CONFIG.size}")
    f = _CONFIG.unpack(data)
    return Configuration(device_id=f[9], period=f[1], skip_factor=f[2], syncin_mode=f[3],
                         syncin_skip_factor=f[4], syncin_offset=f[5], date=f[6], time=f[7],
                         num_devices=f[8], mtdata_length=f[10], output_mode=f[11], output_settings=f[12])
