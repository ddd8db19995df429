"""Xsens legacy MTData (MID 0x32) of the first-generation MTi: a fixed layout with no item IDs, set by
OutputMode and OutputSettings, so the host must know both (ReqConfiguration reports them).

Pure codec.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass, field

from core.protocols.xbus import XbusError
from core.protocols.xbus_mtdata2 import FP1220_SCALE, Fmt, to_fixed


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
    return [to_fixed(v, Fmt.FP1220)[0] for v in values]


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
