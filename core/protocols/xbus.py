"""Xsens Xbus: framing, message IDs, error/baud codes, MTData2 items and the legacy MTData (0x32) layout.

Pure codec (bytes <-> typed values). Facts from Xsens' low-level communication manuals and the MT0100P
manual of the first-generation MTi; see docs/protocols/xbus.md for the decisions on what they leave open.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from enum import IntEnum

from core.protocols.stream import StreamDecoder

PREAMBLE = 0xFA
BID_MASTER = 0xFF  # the only bus ID on a point-to-point serial line
EXT_LEN = 0xFF  # LEN byte announcing a 16-bit big-endian length
MAX_DATA = 8192 - 7  # the manual's 8192-byte maximum message, less the extended header and checksum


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
    Only BID 0xFF starts a frame: on a serial line the device never uses another bus ID."""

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
            if n == EXT_LEN:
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
                return out
            if sum(memoryview(buf)[1:end]) & 0xFF:
                self.stats.bad_checksum += 1
                self._drop(buf, 1)
                continue
            out.append(Message(buf[2], bytes(buf[head:end - 1]), buf[1]))
            del buf[:end]


class XbusError(ValueError):
    """A message whose envelope is fine but whose contents do not parse."""


# ---------------------------------------------------------------------------------------------- MTData2

class DataId(IntEnum):
    """MTData2 data identifiers with the format and frame bits clear."""

    TEMPERATURE = 0x0810
    UTC_TIME = 0x1010
    PACKET_COUNTER = 0x1020
    SAMPLE_TIME_FINE = 0x1060
    SAMPLE_TIME_COARSE = 0x1070
    QUATERNION = 0x2010
    ROTATION_MATRIX = 0x2020
    EULER_ANGLES = 0x2030
    BARO_PRESSURE = 0x3010
    DELTA_V = 0x4010
    ACCELERATION = 0x4020
    FREE_ACCELERATION = 0x4030
    ACCELERATION_HR = 0x4040
    RATE_OF_TURN = 0x8020
    DELTA_Q = 0x8030
    RATE_OF_TURN_HR = 0x8040
    MAGNETIC_FIELD = 0xC020
    VELOCITY_XYZ = 0xD010
    STATUS_BYTE = 0xE010
    STATUS_WORD = 0xE020


class Fmt(IntEnum):
    FLOAT32 = 0
    FP1220 = 1
    FP1632 = 2
    FLOAT64 = 3


class Frame(IntEnum):
    ENU = 0x0
    NED = 0x4
    NWU = 0x8


FORMAT_MASK = 0x0003
FRAME_MASK = 0x000C
FREQ_MAX = 0xFFFF  # on Set: the item's maximum; in a reply: sent with every packet

# Components of each real-valued item; integer items have a struct code instead.
REAL_COUNT = {DataId.TEMPERATURE: 1, DataId.QUATERNION: 4, DataId.ROTATION_MATRIX: 9,
              DataId.EULER_ANGLES: 3, DataId.DELTA_V: 3, DataId.ACCELERATION: 3,
              DataId.FREE_ACCELERATION: 3, DataId.ACCELERATION_HR: 3, DataId.RATE_OF_TURN: 3,
              DataId.DELTA_Q: 4, DataId.RATE_OF_TURN_HR: 3, DataId.MAGNETIC_FIELD: 3,
              DataId.VELOCITY_XYZ: 3}
INT_CODE = {DataId.PACKET_COUNTER: "H", DataId.SAMPLE_TIME_FINE: "I", DataId.SAMPLE_TIME_COARSE: "I",
            DataId.BARO_PRESSURE: "I", DataId.STATUS_BYTE: "B", DataId.STATUS_WORD: "I"}
REAL_SIZE = {Fmt.FLOAT32: 4, Fmt.FP1220: 4, Fmt.FP1632: 6, Fmt.FLOAT64: 8}
FP1220_SCALE = float(1 << 20)
FP1632_SCALE = float(1 << 32)

Value = tuple[float, ...] | int | bytes


def base_id(xdi: int) -> int:
    """The data identifier without its format and frame bits."""
    return xdi & ~(FORMAT_MASK | FRAME_MASK) & 0xFFFF


def _real_struct(count: int, fmt: int) -> struct.Struct:
    code = {Fmt.FLOAT32: "f", Fmt.FP1220: "i", Fmt.FP1632: "Ih", Fmt.FLOAT64: "d"}[Fmt(fmt)]
    return struct.Struct(">" + code * count)


_REAL_STRUCTS = {(b, f): _real_struct(n, f) for b, n in REAL_COUNT.items() for f in Fmt}
_INT_STRUCTS = {b: struct.Struct(">" + c) for b, c in INT_CODE.items()}


def _to_fixed(x: float, fmt: int) -> tuple[int, ...]:
    if fmt == Fmt.FP1220:
        return (max(-(1 << 31), min((1 << 31) - 1, round(x * FP1220_SCALE))),)
    v = max(-(1 << 47), min((1 << 47) - 1, round(x * FP1632_SCALE)))  # i16 integer part, u32 fraction
    return (v & 0xFFFFFFFF, v >> 32)


def encode_item(xdi: int, value: Value) -> bytes:
    """One MTData2 item: XDI u16, size u8, payload in the number format of the XDI's low bits."""
    b = base_id(xdi)
    if b in REAL_COUNT:
        assert not isinstance(value, int | bytes)
        fmt = xdi & FORMAT_MASK
        if len(value) != REAL_COUNT[DataId(b)]:
            raise ValueError(f"item {xdi:#06x} takes {REAL_COUNT[DataId(b)]} values, got {len(value)}")
        raw: list[float | int] = (list(value) if fmt in (Fmt.FLOAT32, Fmt.FLOAT64)
                                  else [p for x in value for p in _to_fixed(x, fmt)])
        payload = _REAL_STRUCTS[(DataId(b), Fmt(fmt))].pack(*raw)
    elif b in INT_CODE:
        assert isinstance(value, int)
        payload = _INT_STRUCTS[DataId(b)].pack(value)
    else:
        assert isinstance(value, bytes)
        payload = value
    return struct.pack(">HB", xdi, len(payload)) + payload


def encode_mtdata2(items: Iterable[tuple[int, Value]]) -> bytes:
    return b"".join(encode_item(x, v) for x, v in items)


def _item_decoder(xdi: int) -> tuple[struct.Struct, int] | None:
    """(struct, number format or -1 for integers) of a known item, None for an unknown one."""
    b, fmt = base_id(xdi), xdi & FORMAT_MASK
    if b in REAL_COUNT:
        return _REAL_STRUCTS[(DataId(b), Fmt(fmt))], fmt
    if b in INT_CODE:
        return _INT_STRUCTS[DataId(b)], -1
    return None


# Every known XDI with every format and frame bit pattern, resolved once: decoding is one lookup.
_DECODERS = {b | low: d for b in DataId for low in range(16) if (d := _item_decoder(b | low)) is not None}


def decode_mtdata2(data: bytes) -> dict[int, Value]:
    """{full XDI: value}: reals as tuples, counters/status as int, unknown items as raw bytes (skipped
    by their size byte, as the manual asks). Raises XbusError on a truncated item or a size that does
    not match the item's format."""
    out: dict[int, Value] = {}
    pos, n = 0, len(data)
    while pos < n:
        if pos + 3 > n:
            raise XbusError(f"MTData2 item header truncated at byte {pos}")
        xdi = (data[pos] << 8) | data[pos + 1]
        size = data[pos + 2]
        pos += 3
        if pos + size > n:
            raise XbusError(f"MTData2 item {xdi:#06x} needs {size} bytes, {n - pos} left")
        dec = _DECODERS.get(xdi)
        if dec is None:
            out[xdi] = bytes(data[pos:pos + size])
        else:
            st, fmt = dec
            if size != st.size:
                raise XbusError(f"MTData2 item {xdi:#06x} has {size} bytes, expected {st.size}")
            raw = st.unpack_from(data, pos)
            if fmt < 0:
                out[xdi] = raw[0]
            elif fmt == Fmt.FLOAT32 or fmt == Fmt.FLOAT64:
                out[xdi] = raw
            elif fmt == Fmt.FP1220:
                out[xdi] = tuple(r / FP1220_SCALE for r in raw)
            else:
                out[xdi] = tuple(raw[i + 1] + raw[i] / FP1632_SCALE for i in range(0, len(raw), 2))
        pos += size
    return out


def by_base(items: dict[int, Value]) -> dict[int, Value]:
    """The items keyed by data identifier, format and frame bits cleared."""
    return {x & 0xFFF0: v for x, v in items.items()}


def find(items: dict[int, Value], data_id: int) -> tuple[int, Value] | None:
    """The (full XDI, value) of `data_id` whatever its format and frame bits, or None."""
    for xdi, v in items.items():
        if base_id(xdi) == data_id:
            return xdi, v
    return None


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


# ------------------------------------------------------------------------ Legacy MTData (first generation)

class OutputMode:
    TEMPERATURE = 0x0001
    CALIBRATED = 0x0002
    ORIENTATION = 0x0004
    AUXILIARY = 0x0008
    STATUS = 0x0800


class OutputSettings:
    SAMPLE_COUNTER = 0x00000001
    TIMESTAMP_MASK = 0x00000003
    ORIENT_MASK = 0x0000000C  # 0 quaternion, 4 Euler, 8 matrix
    EULER = 0x00000004
    MATRIX = 0x00000008
    NO_ACC = 0x00000010
    NO_GYR = 0x00000020
    NO_MAG = 0x00000040
    FORMAT_MASK = 0x00000300  # 0 float32, 0x100 fp12.20
    FP1220 = 0x00000100
    NO_AIN1 = 0x00000400
    NO_AIN2 = 0x00000800
    NED = 0x80000000


LEGACY_MODES = (OutputMode.TEMPERATURE | OutputMode.CALIBRATED | OutputMode.ORIENTATION
                | OutputMode.AUXILIARY | OutputMode.STATUS)
LEGACY_PERIOD_HZ = 115200  # unit of Period: 1/115200 s
LEGACY_MIN_PERIOD = 225  # 512 Hz


@dataclass(frozen=True)
class LegacySample:
    """One MTData message; absent parts are None."""

    temperature: float | None = None
    acc: tuple[float, float, float] | None = None
    gyr: tuple[float, float, float] | None = None
    mag: tuple[float, float, float] | None = None
    orientation: tuple[float, ...] | None = None  # 4 (quaternion w,x,y,z), 3 (Euler deg) or 9 (matrix)
    aux: tuple[int, int] | None = None
    status: int | None = None
    sample_counter: int | None = None


@dataclass(frozen=True)
class LegacyLayout:
    """What MTData contains, from OutputMode and OutputSettings; the message carries no item IDs."""

    mode: int
    settings: int
    parts: tuple[str, ...] = field(init=False)
    size: int = field(init=False)

    def __post_init__(self) -> None:
        if self.mode & ~LEGACY_MODES:
            raise XbusError(f"output mode {self.mode:#06x} has bits this codec does not implement")
        if self.settings & OutputSettings.FORMAT_MASK not in (0, OutputSettings.FP1220):
            raise XbusError(f"output settings {self.settings:#010x}: unknown number format")
        if self.settings & OutputSettings.ORIENT_MASK == OutputSettings.ORIENT_MASK:
            raise XbusError(f"output settings {self.settings:#010x}: unknown orientation mode")
        s, m = self.settings, self.mode
        parts: list[str] = []
        if m & OutputMode.TEMPERATURE:
            parts.append("temperature")
        if m & OutputMode.CALIBRATED:
            parts += [p for p, bit in (("acc", OutputSettings.NO_ACC), ("gyr", OutputSettings.NO_GYR),
                                       ("mag", OutputSettings.NO_MAG)) if not s & bit]
        if m & OutputMode.ORIENTATION:
            parts.append("orientation")
        if m & OutputMode.AUXILIARY:
            parts += [p for p, bit in (("ain1", OutputSettings.NO_AIN1), ("ain2", OutputSettings.NO_AIN2))
                      if not s & bit]
        if m & OutputMode.STATUS:
            parts.append("status")
        if s & OutputSettings.TIMESTAMP_MASK == OutputSettings.SAMPLE_COUNTER:
            parts.append("sample_counter")
        object.__setattr__(self, "parts", tuple(parts))
        object.__setattr__(self, "size", sum(self._part_size(p) for p in parts))

    @property
    def orientation_count(self) -> int:
        counts = {0: 4, OutputSettings.EULER: 3, OutputSettings.MATRIX: 9}
        return counts[self.settings & OutputSettings.ORIENT_MASK]

    @property
    def real_code(self) -> str:
        return "i" if self.settings & OutputSettings.FP1220 else "f"

    def _part_size(self, part: str) -> int:
        reals = {"temperature": 1, "acc": 3, "gyr": 3, "mag": 3, "orientation": self.orientation_count}
        return 4 * reals[part] if part in reals else {"ain1": 2, "ain2": 2, "status": 1}.get(part, 2)


def _legacy_reals(layout: LegacyLayout, values: Sequence[float]) -> list[float | int]:
    if layout.real_code == "f":
        return list(values)
    return [_to_fixed(v, Fmt.FP1220)[0] for v in values]


def encode_mtdata(layout: LegacyLayout, s: LegacySample) -> bytes:
    out = bytearray()
    aux = s.aux or (0, 0)
    for part in layout.parts:
        if part == "ain1" or part == "ain2":
            out += struct.pack(">H", aux[0] if part == "ain1" else aux[1])
        elif part == "status":
            out.append((s.status or 0) & 0xFF)
        elif part == "sample_counter":
            out += struct.pack(">H", (s.sample_counter or 0) & 0xFFFF)
        else:
            v = getattr(s, part)
            if v is None:
                raise ValueError(f"layout includes {part} but the sample has none")
            v = (v,) if part == "temperature" else tuple(v)
            out += struct.pack(">" + layout.real_code * len(v), *_legacy_reals(layout, v))
    return bytes(out)


def decode_mtdata(layout: LegacyLayout, data: bytes) -> LegacySample:
    if len(data) != layout.size:
        raise XbusError(f"MTData of {len(data)} bytes, layout {layout.mode:#06x}/{layout.settings:#x} "
                        f"has {layout.size}")
    fields: dict[str, object] = {}
    aux = [0, 0]
    pos = 0
    code = layout.real_code
    for part in layout.parts:
        if part in ("ain1", "ain2"):
            aux[part == "ain2"] = struct.unpack_from(">H", data, pos)[0]
            fields["aux"] = tuple(aux)
            pos += 2
        elif part == "status":
            fields["status"] = data[pos]
            pos += 1
        elif part == "sample_counter":
            fields["sample_counter"] = struct.unpack_from(">H", data, pos)[0]
            pos += 2
        else:
            n = layout._part_size(part) // 4
            raw = struct.unpack_from(">" + code * n, data, pos)
            vals = raw if code == "f" else tuple(r / FP1220_SCALE for r in raw)
            fields[part] = vals[0] if part == "temperature" else tuple(vals)
            pos += 4 * n
    return LegacySample(**fields)  # type: ignore[arg-type]
