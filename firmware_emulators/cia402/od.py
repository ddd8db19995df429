"""The drive's object dictionary: the shipped EDS (parsed by canopen) plus the node's current values.

Every SDO or PDO access goes through `read`/`write`, which check existence, access, size and range and
answer with a CiA 301 abort code instead of raising. The drive hooks validators and write callbacks.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import resources
from pathlib import Path

import canopen.objectdictionary as cod

from core.protocols.canopen import SdoAbort

EDS_PATH = Path(str(resources.files("firmware_emulators.cia402") / "lead_drive.eds"))

Key = tuple[int, int]
Value = int | float | str | bytes | bytearray
Validator = Callable[[Value], SdoAbort | None]


def size_of(var: cod.ODVariable) -> int | None:
    """Bytes of a fixed-size object; None for strings and domains."""
    if var.data_type is None or var.data_type not in var.STRUCT_TYPES:
        return None
    return int(var.STRUCT_TYPES[var.data_type].size)


class AccessError(Exception):
    def __init__(self, code: SdoAbort) -> None:
        super().__init__(f"SDO abort 0x{code:08X} ({code.name})")
        self.code = code


class ObjectStore:
    def __init__(self, node_id: int, eds: str | Path = EDS_PATH) -> None:
        self.node_id = node_id
        self.od = cod.import_od(str(eds), node_id)
        self.values: dict[Key, Value] = {}
        self.validators: dict[Key, Validator] = {}
        self.on_write: dict[Key, Callable[[Value], None]] = {}
        self.reset(0x0000, 0xFFFF)

    def reset(self, first: int, last: int) -> None:
        """Back to the EDS defaults for indices first..last (communication area: 0x1000-0x1FFF)."""
        for obj in self.od.values():
            if not first <= obj.index <= last:
                continue
            for var in self._vars(obj):
                default = var.default if var.default is not None else (
                    "" if var.data_type in (cod.VISIBLE_STRING, cod.UNICODE_STRING) else
                    b"" if var.data_type in (cod.OCTET_STRING, cod.DOMAIN) else 0)
                self.values[(var.index, var.subindex)] = default

    @staticmethod
    def _vars(obj: cod.ODVariable | cod.ODRecord | cod.ODArray) -> list[cod.ODVariable]:
        return [obj] if isinstance(obj, cod.ODVariable) else list(obj.values())

    def variable(self, index: int, subindex: int) -> cod.ODVariable:
        if index not in self.od:
            raise AccessError(SdoAbort.NO_OBJECT)
        obj = self.od[index]
        if isinstance(obj, cod.ODVariable):
            if subindex != 0:
                raise AccessError(SdoAbort.NO_SUBINDEX)
            return obj
        if subindex not in obj:
            raise AccessError(SdoAbort.NO_SUBINDEX)
        var: cod.ODVariable = obj[subindex]
        return var

    # --- typed access for the drive itself (no access checks) -----------------------------------------
    def __getitem__(self, key: Key) -> int:
        value = self.values[key]
        assert isinstance(value, int)
        return value

    def __setitem__(self, key: Key, value: int) -> None:
        self.values[key] = value

    # --- access from the bus ----------------------------------------------------------------------------
    def read(self, index: int, subindex: int) -> bytes:
        var = self.variable(index, subindex)
        if not var.readable:
            raise AccessError(SdoAbort.WRITE_ONLY)
        raw: bytes = var.encode_raw(self.values[(index, subindex)])
        return raw

    def write(self, index: int, subindex: int, data: bytes, *, from_pdo: bool = False) -> None:
        var = self.variable(index, subindex)
        if not var.writable and not from_pdo:
            raise AccessError(SdoAbort.READ_ONLY)
        size = size_of(var)
        if size is not None:
            if len(data) > size:
                raise AccessError(SdoAbort.LENGTH_TOO_HIGH)
            if len(data) < size:
                raise AccessError(SdoAbort.LENGTH_TOO_LOW)
        value = var.decode_raw(data)
        if isinstance(value, int):
            if var.min is not None and value < var.min:
                raise AccessError(SdoAbort.VALUE_TOO_LOW)
            if var.max is not None and value > var.max:
                raise AccessError(SdoAbort.VALUE_TOO_HIGH)
        check = self.validators.get((index, subindex))
        if check is not None and (code := check(value)) is not None:
            raise AccessError(code)
        self.values[(index, subindex)] = value
        callback = self.on_write.get((index, subindex))
        if callback is not None:
            callback(value)

    def mappable_bits(self, index: int, subindex: int) -> int:
        """Size in bits of a mappable object, or an abort."""
        var = self.variable(index, subindex)
        size = size_of(var)
        if not var.pdo_mappable or size is None:
            raise AccessError(SdoAbort.NOT_MAPPABLE)
        return size * 8
