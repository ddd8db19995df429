"""ONI 1.0 recordings (OpenNI2's Recorder / OniFile player): records, nodes, seek tables and depth codecs.

A pure codec: `decode_frames(data)` turns a file's bytes into frames; `read_frames(path)` is the one
convenience that reads a file. Layout (little-endian, packed), from OpenNI2's OniDataRecords and
XnStreamCompression:
- file header, 24 B: "NI10", version u8 major, u8 minor, u16 maintenance, u32 build, u64 maxTimeStamp,
  u32 maxNodeId;
- record header, 28 B: "NIR\\0", u32 type, u32 nodeId, u32 fieldsSize (including these 28 bytes),
  u32 payloadSize, u64 undoRecordPos; the next record follows the payload;
- strings: u32 length including the NUL, then the bytes.
Linux recordings are zero-padded to twice their length (a truncate bug in the library): reading stops
at the End record.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

FILE_MAGIC = b"NI10"
RECORD_MAGIC = b"NIR\0"
_FILE = struct.Struct("<4sBBHIQI")
_RECORD = struct.Struct("<4sIIIIQ")
_SEEK_ENTRY = struct.Struct("<QIQ")

INT_PROPERTY = 0x03
REAL_PROPERTY = 0x04
STRING_PROPERTY = 0x05
GENERAL_PROPERTY = 0x06
NODE_REMOVED = 0x07
NODE_DATA_BEGIN = 0x08
NODE_STATE_READY = 0x09
NEW_DATA = 0x0A
END = 0x0B
NODE_ADDED = 0x0D
SEEK_TABLE = 0x0E
NODE_TYPE_DEPTH = 2
_PROPERTIES = (INT_PROPERTY, REAL_PROPERTY, STRING_PROPERTY, GENERAL_PROPERTY)


class OniError(ValueError):
    """The bytes are not a readable ONI file; says where and why."""


@dataclass(frozen=True)
class Record:
    type: int
    node_id: int
    offset: int  # of the record header in the file
    fields: bytes  # after the 28-byte header
    payload: bytes
    undo: int


@dataclass
class Node:
    node_id: int
    name: str
    node_type: int
    codec: str  # FourCC: "16zT", "16zP", "NONE", ...
    num_frames: int
    min_ts: int
    max_ts: int
    seek_table_pos: int
    properties: dict[str, int | float | bytes] = field(default_factory=dict)


@dataclass(frozen=True)
class SeekEntry:
    timestamp_us: int
    config_id: int
    file_pos: int


@dataclass(frozen=True)
class OniFrame:
    node_id: int
    index: int  # the Recorder's frame number, 1..N
    timestamp_us: int  # rebased by the Recorder: the first frame is 0
    width: int
    height: int
    depth: NDArray[np.uint16]  # (height, width) millimetres, 0 = no reading


def _string(buf: bytes, pos: int, where: int) -> tuple[str, int]:
    if pos + 4 > len(buf):
        raise OniError(f"record at {where}: string length runs past the record")
    (n,) = struct.unpack_from("<I", buf, pos)
    if n == 0 or pos + 4 + n > len(buf):
        raise OniError(f"record at {where}: string of {n} bytes runs past the record")
    return buf[pos + 4:pos + 4 + n - 1].decode("latin-1"), pos + 4 + n


def header(data: bytes) -> tuple[tuple[int, int, int, int], int, int]:
    """(version, maxTimeStamp, maxNodeId) of a file; OniError if it is not ONI 1.0.0.4 - 1.0.1.0."""
    if len(data) < _FILE.size:
        raise OniError(f"{len(data)} bytes is too short for an ONI file header ({_FILE.size})")
    magic, major, minor, maint, build, max_ts, max_node = _FILE.unpack_from(data)
    if magic != FILE_MAGIC:
        raise OniError(f"not an ONI file: magic {magic!r}, expected {FILE_MAGIC!r}")
    version = (major, minor, maint, build)
    if not (1, 0, 0, 4) <= version <= (1, 0, 1, 0):
        raise OniError(f"ONI version {'.'.join(map(str, version))} is not 1.0.0.4 - 1.0.1.0")
    return version, max_ts, max_node


def records(data: bytes, *, partial: bool = False) -> Iterator[Record]:
    """Every record up to and including End; OniError at a broken or truncated record. With `partial`
    (a file still being written), the records so far: a truncated last record ends the iteration."""
    header(data)
    pos = _FILE.size
    while True:
        if pos + _RECORD.size > len(data):
            if partial:
                return
            raise OniError(f"file ends at {len(data)} inside a record header at {pos} (no End record)")
        magic, rtype, node, fields_size, payload_size, undo = _RECORD.unpack_from(data, pos)
        if magic != RECORD_MAGIC:
            raise OniError(f"no record magic at {pos}: {magic!r}")
        end = pos + fields_size + payload_size
        if partial and end > len(data):
            return
        if fields_size < _RECORD.size or end > len(data):
            raise OniError(f"record at {pos} (type {rtype:#x}) claims {fields_size}+{payload_size} bytes, "
                           f"past the file's end at {len(data)}")
        yield Record(rtype, node, pos, data[pos + _RECORD.size:pos + fields_size],
                     data[pos + fields_size:end], undo)
        if rtype == END:
            return
        pos = end


def end_offset(data: bytes) -> int:
    """Where the file's real content ends (after the End record); the rest is the library's padding."""
    *_, last = records(data)  # records() ends at End or raises
    return last.offset + _RECORD.size


def _node_added(rec: Record) -> Node:
    name, pos = _string(rec.fields, 0, rec.offset)
    if pos + 36 > len(rec.fields):
        raise OniError(f"NodeAdded at {rec.offset}: fields too short")
    node_type, codec, frames, min_ts, max_ts, seek = struct.unpack_from("<I4sIQQQ", rec.fields, pos)
    return Node(rec.node_id, name, node_type, codec.decode("latin-1"), frames, min_ts, max_ts, seek)


def _property(rec: Record) -> tuple[str, int | float | bytes]:
    name, pos = _string(rec.fields, 0, rec.offset)
    if pos + 4 > len(rec.fields):
        raise OniError(f"property record at {rec.offset}: no value size")
    (size,) = struct.unpack_from("<I", rec.fields, pos)
    value = rec.fields[pos + 4:pos + 4 + size]
    if len(value) != size:
        raise OniError(f"property {name!r} at {rec.offset}: value of {size} bytes runs past the record")
    if rec.type == INT_PROPERTY and size == 8:
        return name, int.from_bytes(value, "little")
    if rec.type == REAL_PROPERTY and size == 8:
        return name, float(struct.unpack("<d", value)[0])
    return name, value


def nodes(data: bytes) -> dict[int, Node]:
    """Each node with its properties as they stand at the end of the file."""
    out: dict[int, Node] = {}
    for rec in records(data):
        if rec.type == NODE_ADDED:
            out[rec.node_id] = _node_added(rec)
        elif rec.type in _PROPERTIES and rec.node_id in out:
            name, value = _property(rec)
            out[rec.node_id].properties[name] = value
    return out


def seek_table(data: bytes, node: Node) -> list[SeekEntry]:
    """The node's seek table: entry k (1..N) says where frame k's NewData record is. Entry 0 is unused."""
    for rec in records(data):
        if rec.type == SEEK_TABLE and rec.node_id == node.node_id:
            n = len(rec.payload) // _SEEK_ENTRY.size
            return [SeekEntry(*_SEEK_ENTRY.unpack_from(rec.payload, i * _SEEK_ENTRY.size)) for i in range(n)]
    raise OniError(f"node {node.node_id} ({node.name}) has no seek table")


def _frame_size(node: Node, where: int) -> tuple[int, int]:
    crop = node.properties.get("xnCropping")
    if isinstance(crop, bytes) and len(crop) >= 12:
        enabled, _x, _y, w, h = struct.unpack_from("<IHHHH", crop)
        if enabled:
            return w, h
    mode = node.properties.get("xnMapOutputMode")
    if not isinstance(mode, bytes) or len(mode) < 8:
        raise OniError(f"NewData at {where}: node {node.node_id} has no xnMapOutputMode (frame size)")
    w, h = struct.unpack_from("<II", mode)
    return w, h


def decode_frames(data: bytes) -> Iterator[OniFrame]:
    """The depth frames of every depth node, in file order, each decoded with its node's codec."""
    known: dict[int, Node] = {}
    for rec in records(data):
        if rec.type == NODE_ADDED:
            known[rec.node_id] = _node_added(rec)
        elif rec.type in _PROPERTIES:
            if rec.node_id in known:  # properties may change mid-file (a new video mode)
                name, value = _property(rec)
                known[rec.node_id].properties[name] = value
        elif rec.type == NEW_DATA:
            node = known.get(rec.node_id)
            if node is None:
                raise OniError(f"NewData at {rec.offset} for node {rec.node_id}, which was never added")
            if node.node_type != NODE_TYPE_DEPTH:
                continue
            if len(rec.fields) < 12:
                raise OniError(f"NewData at {rec.offset}: fields too short")
            ts, number = struct.unpack_from("<QI", rec.fields)
            w, h = _frame_size(node, rec.offset)
            pixels = decode_depth(node.codec, rec.payload, w * h, rec.offset)
            yield OniFrame(rec.node_id, number, ts, w, h, pixels.reshape(h, w))


def read_frames(path: str | Path) -> Iterator[OniFrame]:
    """The depth frames of the ONI file at `path` (see decode_frames)."""
    return decode_frames(Path(path).read_bytes())


def decode_depth(codec: str, payload: bytes, pixels: int, where: int = 0) -> NDArray[np.uint16]:
    if codec == "NONE":
        if len(payload) != 2 * pixels:
            raise OniError(f"NewData at {where}: {len(payload)} bytes of raw depth for {pixels} pixels")
        return np.frombuffer(payload, dtype="<u2").astype(np.uint16)
    if codec in ("16zT", "16zP"):
        out = decode_16z(payload, table=codec == "16zT", where=where, limit=pixels)
        if out.size != pixels:
            raise OniError(f"NewData at {where}: {codec} gave {out.size} pixels, the mode has {pixels}")
        return out
    raise OniError(f"NewData at {where}: codec {codec!r} is not a depth codec this reader knows")


def decode_16z(payload: bytes, *, table: bool, where: int = 0,
               limit: int | None = None) -> NDArray[np.uint16]:
    """16z (values) or 16zT (indices into an embedded table of the frame's sorted distinct values).

    After the optional table (u16 n, n x u16 values) and the first value (u16): each byte below 0xE0 is
    two nibbles, each a difference d = previous - next encoded as d + 6, where a low nibble 0xD is padding
    and 0xF announces an escape; 0xFF is an escape alone; 0xE1-0xFE repeats the value 2*(byte - 0xE0)
    times. An escape byte with its top bit set is a difference + 192; otherwise it and the next byte are
    the new value, big-endian. OniError once the values outnumber `limit` (the frame's pixels): a run
    byte repeats up to 60 values, so a bad payload would otherwise grow 60 times its size.
    """
    pos = 0
    values: NDArray[np.uint16] | None = None
    if table:
        if len(payload) < 2:
            raise OniError(f"NewData at {where}: 16zT payload of {len(payload)} bytes")
        (n,) = struct.unpack_from("<H", payload)
        if 2 + 2 * n > len(payload):
            raise OniError(f"NewData at {where}: 16zT table of {n} values runs past the payload")
        values = np.frombuffer(payload, dtype="<u2", count=n, offset=2).astype(np.uint16)
        pos = 2 + 2 * n
    if pos + 2 > len(payload):
        raise OniError(f"NewData at {where}: 16z payload has no first value")
    (cur,) = struct.unpack_from("<H", payload, pos)
    pos += 2
    out = [cur]
    end = len(payload)
    try:
        while pos < end:
            c = payload[pos]
            pos += 1
            if c == 0xFF or (c < 0xE0 and c & 0x0F == 0x0F):
                if c != 0xFF:
                    cur = (cur - ((c >> 4) - 6)) & 0xFFFF
                    out.append(cur)
                e = payload[pos]
                pos += 1
                if e & 0x80:
                    cur = (cur - (e - 192)) & 0xFFFF
                else:
                    cur = (e << 8) | payload[pos]
                    pos += 1
                out.append(cur)
            elif c < 0xE0:
                cur = (cur - ((c >> 4) - 6)) & 0xFFFF
                out.append(cur)
                if c & 0x0F != 0x0D:
                    cur = (cur - ((c & 0x0F) - 6)) & 0xFFFF
                    out.append(cur)
            else:
                out.extend([cur] * (2 * (c - 0xE0)))
                if limit is not None and len(out) > limit:  # runs are the only way to grow fast
                    raise OniError(f"NewData at {where}: 16z gives more than the mode's {limit} pixels")
    except IndexError:
        raise OniError(f"NewData at {where}: 16z escape cut off at the payload's end") from None
    idx = np.array(out, dtype=np.uint16)
    if values is None:
        return idx
    if idx.size and int(idx.max()) >= values.size:
        raise OniError(f"NewData at {where}: 16zT index {int(idx.max())} beyond its table of {values.size}")
    return values[idx]


def encode_16z(depth: NDArray[np.uint16], *, table: bool) -> bytes:
    """The inverse of decode_16z, as the library's encoder writes it (for tests and golden vectors)."""
    flat = np.asarray(depth, dtype=np.uint16).ravel()
    if flat.size == 0:
        raise ValueError("nothing to encode")
    out = bytearray()
    if table:
        values, idx = np.unique(flat, return_inverse=True)
        out += struct.pack("<H", values.size) + values.astype("<u2").tobytes()
        seq = idx.astype(np.int64).tolist()
    else:
        seq = flat.astype(np.int64).tolist()
    out += struct.pack("<H", seq[0])
    last = seq[0]
    half: int | None = None  # a high nibble waiting for its partner
    zeros = 0  # pending pairs of repeated values
    for cur in seq[1:]:
        d = last - cur
        if abs(d) <= 6:
            if half is None:
                half = (d + 6) << 4
            else:
                byte = half + d + 6
                half = None
                if byte == 0x66:
                    zeros += 1
                    if zeros == 15:
                        out.append(0xEF)
                        zeros = 0
                else:
                    if zeros:
                        out.append(0xE0 + zeros)
                        zeros = 0
                    out.append(byte)
        else:
            if zeros:
                out.append(0xE0 + zeros)
                zeros = 0
            out.append(0xFF if half is None else half + 0x0F)
            half = None
            if abs(d) <= 63:
                out.append(d + 192)
            else:
                out += struct.pack(">H", cur)
        last = cur
    if half is not None:
        out.append(half + 0x0D)
    if zeros:
        out.append(0xE0 + zeros)
    return bytes(out)
