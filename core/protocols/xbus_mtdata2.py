"""Xsens MTData2 (MID 0x36): a sequence of (XDI u16, size u8, payload) items in four number formats.

Pure codec. Only configured items are present; unknown ones are kept as bytes, skipped by their size.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable
from enum import IntEnum

from core.protocols.xbus import XbusError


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


def to_fixed(x: float, fmt: int) -> tuple[int, ...]:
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
                                  else [p for x in value for p in to_fixed(x, fmt)])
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
