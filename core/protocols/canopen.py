"""CiA 301 frame codecs: NMT, heartbeat, SYNC, EMCY and SDO (expedited and segmented), as pure functions.

A frame is (COB-ID, data). Shared by the drive emulator and by tests; the core's client uses the
`canopen` library, so the two sides of the bus are written independently.
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass

NMT_ID = 0x000
SYNC_ID = 0x080
EMCY_BASE = 0x080
TPDO_BASE = (0x180, 0x280, 0x380, 0x480)
RPDO_BASE = (0x200, 0x300, 0x400, 0x500)
SDO_TX_BASE = 0x580  # server -> client
SDO_RX_BASE = 0x600  # client -> server
HEARTBEAT_BASE = 0x700


class NmtCommand(enum.IntEnum):
    START = 0x01
    STOP = 0x02
    ENTER_PRE_OPERATIONAL = 0x80
    RESET_NODE = 0x81
    RESET_COMMUNICATION = 0x82


class NmtState(enum.IntEnum):
    """The state byte of a heartbeat (0 = the boot-up message)."""

    BOOTUP = 0x00
    STOPPED = 0x04
    OPERATIONAL = 0x05
    PRE_OPERATIONAL = 0x7F


class SdoAbort(enum.IntEnum):
    TOGGLE = 0x05030000
    TIMEOUT = 0x05040000
    BAD_COMMAND = 0x05040001
    UNSUPPORTED_ACCESS = 0x06010000
    WRITE_ONLY = 0x06010001
    READ_ONLY = 0x06010002
    NO_OBJECT = 0x06020000
    NOT_MAPPABLE = 0x06040041
    PDO_TOO_LONG = 0x06040042
    LENGTH_MISMATCH = 0x06070010
    LENGTH_TOO_HIGH = 0x06070012
    LENGTH_TOO_LOW = 0x06070013
    NO_SUBINDEX = 0x06090011
    VALUE_RANGE = 0x06090030
    VALUE_TOO_HIGH = 0x06090031
    VALUE_TOO_LOW = 0x06090032
    GENERAL = 0x08000000
    DEVICE_STATE = 0x08000022


def nmt(command: NmtCommand, node: int) -> tuple[int, bytes]:
    """NMT command to `node` (0 = all nodes)."""
    return NMT_ID, bytes((command, node))


def decode_nmt(data: bytes) -> tuple[NmtCommand, int] | None:
    if len(data) != 2 or data[0] not in NmtCommand._value2member_map_:
        return None
    return NmtCommand(data[0]), data[1]


def heartbeat(node: int, state: NmtState) -> tuple[int, bytes]:
    return HEARTBEAT_BASE + node, bytes((state,))


def emcy(node: int, code: int, register: int, vendor: bytes = bytes(5)) -> tuple[int, bytes]:
    """EMCY: error code (U16 LE), error register 0x1001, 5 manufacturer bytes. Code 0 = error reset."""
    return EMCY_BASE + node, struct.pack("<HB", code, register) + vendor[:5].ljust(5, b"\0")


def decode_emcy(data: bytes) -> tuple[int, int, bytes] | None:
    if len(data) != 8:
        return None
    code, register = struct.unpack_from("<HB", data)
    return code, register, bytes(data[3:])


# --- SDO -------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SdoRequest:
    """A client's SDO frame, decoded. `kind` is one of the CiA 301 client command specifiers."""

    kind: str  # download, download-start (segmented), download-segment, upload, upload-segment, abort,
    #            unsupported
    index: int = 0
    subindex: int = 0
    data: bytes = b""  # expedited download payload, or a segment's payload
    size: int | None = None  # announced size of a segmented download
    toggle: int = 0
    last: bool = False  # a download segment with c = 1
    abort_code: int = 0


def decode_sdo_request(data: bytes) -> SdoRequest:
    """Never raises: a frame that is not an 8-byte SDO request comes back as kind 'unsupported'."""
    if len(data) != 8:
        return SdoRequest("unsupported")
    cmd = data[0]
    ccs = cmd >> 5
    index, subindex = struct.unpack_from("<HB", data, 1)
    if ccs == 1:  # initiate download
        e, s = bool(cmd & 0x02), bool(cmd & 0x01)
        if e:
            n = 4 - ((cmd >> 2) & 0x3) if s else 4
            return SdoRequest("download", index, subindex, bytes(data[4:4 + n]), size=n if s else None)
        size = struct.unpack_from("<I", data, 4)[0] if s else None
        return SdoRequest("download-start", index, subindex, size=size)
    if ccs == 0:  # download segment
        n = 7 - ((cmd >> 1) & 0x7)
        return SdoRequest("download-segment", data=bytes(data[1:1 + n]), toggle=(cmd >> 4) & 1,
                          last=bool(cmd & 1))
    if ccs == 2:
        return SdoRequest("upload", index, subindex)
    if ccs == 3:
        return SdoRequest("upload-segment", toggle=(cmd >> 4) & 1)
    if ccs == 4:
        return SdoRequest("abort", index, subindex, abort_code=struct.unpack_from("<I", data, 4)[0])
    return SdoRequest("unsupported", index, subindex)


def sdo_download_request(index: int, subindex: int, value: bytes) -> bytes:
    """Client: expedited download (1-4 bytes, size indicated)."""
    if not 1 <= len(value) <= 4:
        raise ValueError("an expedited download carries 1 to 4 bytes")
    cmd = 0x23 | ((4 - len(value)) << 2)
    return bytes((cmd,)) + struct.pack("<HB", index, subindex) + value.ljust(4, b"\0")


def sdo_upload_request(index: int, subindex: int) -> bytes:
    return struct.pack("<BHB4x", 0x40, index, subindex)


def sdo_download_response(index: int, subindex: int) -> bytes:
    return struct.pack("<BHB4x", 0x60, index, subindex)


def sdo_download_segment_response(toggle: int) -> bytes:
    return bytes((0x20 | (toggle << 4),)) + bytes(7)


def sdo_upload_response(index: int, subindex: int, value: bytes) -> bytes:
    """Server: expedited upload for 1-4 bytes, else (empty, or longer) a segmented upload's initiate frame."""
    if 1 <= len(value) <= 4:
        n = len(value)
        return (bytes((0x43 | ((4 - n) << 2),)) + struct.pack("<HB", index, subindex)
                + value.ljust(4, b"\0"))
    return struct.pack("<BHBI", 0x41, index, subindex, len(value))


def sdo_upload_segment_response(toggle: int, chunk: bytes, last: bool) -> bytes:
    if len(chunk) > 7:
        raise ValueError("a segment carries at most 7 bytes")
    cmd = (toggle << 4) | ((7 - len(chunk)) << 1) | int(last)
    return bytes((cmd,)) + chunk.ljust(7, b"\0")


def sdo_abort(index: int, subindex: int, code: int) -> bytes:
    return struct.pack("<BHBI", 0x80, index, subindex, code)


def decode_sdo_response(data: bytes) -> tuple[str, int, int, bytes | int] | None:
    """Client side, expedited only: ('upload', idx, sub, value) | ('download', idx, sub, b'') |
    ('abort', idx, sub, code). Anything else is None."""
    if len(data) != 8:
        return None
    cmd = data[0]
    index, subindex = struct.unpack_from("<HB", data, 1)
    if cmd == 0x60:
        return "download", index, subindex, b""
    if cmd == 0x80:
        return "abort", index, subindex, struct.unpack_from("<I", data, 4)[0]
    if cmd & 0xE3 == 0x43:
        n = 4 - ((cmd >> 2) & 3)
        return "upload", index, subindex, bytes(data[4:4 + n])
    return None
