"""SCIP 2.0, the command protocol of Hokuyo URG/UTM laser range finders: commands, replies, line
checksums and the 2/3/4-character encodings (spec C-42-03320B). Pure: bytes in, typed frames out.

A reply is: echo of the command, status line (2 characters + checksum), data lines (each + checksum),
then an empty line. Measurement data is cut into lines of 64 characters; a value may span two lines.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from core.protocols.stream import StreamDecoder

LINE_CHARS = 64  # data characters per line, before the checksum
TIMESTAMP_MODULUS = 1 << 24  # the sensor's millisecond timer is 24 bits wide
MEASURE_COMMANDS = {"GD": 3, "GS": 2, "MD": 3, "MS": 2}  # command -> characters per value
INFO_COMMANDS = ("VV", "PP", "II")  # their data lines are KEY:VALUE;checksum
MAX_STEP = 9999  # four decimal digits in a measurement command
# The longest reply: echo (MD + 13 digits + ';' + 16-character tag), status, time stamp, then 10000
# 3-character values in 64-character lines, each line + checksum + LF, and the closing LF.
MAX_REPLY = (2 + 13 + 17 + 1) + 4 + 6 + 30000 + 2 * -(-30000 // LINE_CHARS) + 1
STATUS_NAMES = {
    "00": "ok", "99": "scan data", "01": "bad start step", "02": "bad end step", "03": "bad cluster count",
    "04": "end step out of range", "05": "end step before start step", "06": "bad scan interval",
    "07": "bad number of scans", "0C": "parameters missing", "0E": "undefined command",
    "0G": "string longer than 16 characters", "0H": "string has invalid characters", "10": "laser is off",
}


def checksum(data: bytes) -> int:
    """The line checksum: the low 6 bits of the byte sum, plus 0x30."""
    return (sum(data) & 0x3F) + 0x30


def with_checksum(data: bytes) -> bytes:
    return data + bytes((checksum(data),))


def encode_int(value: int, nchars: int) -> bytes:
    """`value` in `nchars` characters of 6 bits each, most significant first, each + 0x30."""
    if not 0 <= value < 1 << (6 * nchars):
        raise ValueError(f"{value} does not fit in {nchars} characters")
    return bytes(((value >> (6 * (nchars - 1 - i))) & 0x3F) + 0x30 for i in range(nchars))


def decimal(text: str) -> int:
    """A decimal number as SCIP writes one: ASCII digits only. int() would also take signs, spaces,
    underscores and every script's digits, and str.isdigit() takes '¹', which int() then refuses."""
    if not (text.isascii() and text.isdigit()):
        raise ValueError(f"{text!r} is not a decimal number")
    return int(text)


def decode_int(chars: bytes) -> int:
    value = 0
    for c in chars:
        if not 0x30 <= c < 0x70:
            raise ValueError(f"{chars!r} is not SCIP-encoded")
        value = (value << 6) | (c - 0x30)
    return value


def encode_values(values: NDArray[np.integer] | Sequence[int], nchars: int) -> bytes:
    v = np.asarray(values, dtype=np.int64)
    if v.size and (v.min() < 0 or v.max() >= 1 << (6 * nchars)):
        raise ValueError(f"values outside 0..{(1 << (6 * nchars)) - 1}")
    shifts = np.arange(nchars - 1, -1, -1, dtype=np.int64) * 6
    chars = ((v[:, None] >> shifts) & 0x3F) + 0x30
    return chars.astype(np.uint8).tobytes()


def decode_values(data: bytes, nchars: int) -> NDArray[np.uint32]:
    """Decode a run of `nchars`-character values. Raises ValueError on a bad length or character."""
    a = np.frombuffer(data, dtype=np.uint8)
    if a.size % nchars:
        raise ValueError(f"{a.size} characters is not a whole number of {nchars}-character values")
    if a.size and (a.min() < 0x30 or a.max() >= 0x70):
        raise ValueError("character outside the SCIP encoding")
    six = (a.reshape(-1, nchars) - 0x30).astype(np.uint32)
    out: NDArray[np.uint32] = six[:, 0].copy()
    for i in range(1, nchars):
        out = (out << np.uint32(6)) | six[:, i]
    return out


def data_block(payload: bytes) -> list[bytes]:
    """Cut encoded data into 64-character lines (the last may be shorter), without checksums."""
    return [payload[i:i + LINE_CHARS] for i in range(0, len(payload), LINE_CHARS)]


# ---------------------------------------------------------------- host -> sensor

@dataclass(frozen=True)
class Command:
    """One command line as the sensor receives it: name (`MD`, `%ST`, `SCIP2.0`), parameters, tag."""

    name: str
    params: str = ""
    tag: str = ""  # the optional string after ';', echoed back (at most 16 characters)

    def encode(self) -> bytes:
        return (self.name + self.params + (";" + self.tag if self.tag else "")).encode("latin-1") + b"\n"

    @property
    def echo(self) -> bytes:
        return self.encode()[:-1]


def parse_command(line: bytes) -> Command:
    """Split a received command line (without its LF). Never raises: unknown bytes stay in the fields."""
    text = line.decode("latin-1")
    body, _, tag = text.partition(";")
    if body.startswith("SCIP2.0"):
        return Command("SCIP2.0", body[7:], tag)
    n = 3 if body.startswith("%") else 2
    return Command(body[:n], body[n:], tag)


@dataclass(frozen=True)
class Measure:
    """The parameters of GD/GS/MD/MS: steps start..end, `cluster` steps per value (0 counts as 1),
    `skip` scans left out between two sent (MD/MS), `scans` to send (0 = until QT)."""

    command: str
    start: int
    end: int
    cluster: int = 1
    skip: int = 0
    scans: int = 0

    @property
    def nchars(self) -> int:
        return MEASURE_COMMANDS[self.command]

    @property
    def group(self) -> int:
        """Steps per value: a cluster count of 0 means 1 (kept as sent, since the echo repeats it)."""
        return max(self.cluster, 1)

    @property
    def count(self) -> int:
        """Values per scan."""
        return -(-(self.end - self.start + 1) // self.group)

    @property
    def streaming(self) -> bool:
        return self.command in ("MD", "MS")

    def params(self, scans: int | None = None) -> str:
        p = f"{self.start:04d}{self.end:04d}{self.cluster:02d}"
        if self.streaming:
            p += f"{self.skip:01d}{self.scans if scans is None else scans:02d}"
        return p

    def command_line(self, tag: str = "") -> Command:
        return Command(self.command, self.params(), tag)


class ScipStatus(ValueError):
    """A command the sensor refuses, with the status code it answers."""

    def __init__(self, status: str) -> None:
        super().__init__(f"status {status}: {STATUS_NAMES.get(status, 'error')}")
        self.status = status


_MEASURE_FIELDS = {  # field -> (offset, width, status when not numeric)
    "start": (0, 4, "01"), "end": (4, 4, "02"), "cluster": (8, 2, "03"), "skip": (10, 1, "06"),
    "scans": (11, 2, "07"),
}


def parse_measure(cmd: Command, amin: int, amax: int) -> Measure:
    """Validate a measurement command against the sensor's step range; ScipStatus names the error."""
    if cmd.name not in MEASURE_COMMANDS:
        raise ScipStatus("0E")
    streaming = cmd.name in ("MD", "MS")
    if len(cmd.params) != (13 if streaming else 10):
        raise ScipStatus("0C")
    if len(cmd.tag) > 16:
        raise ScipStatus("0G")
    fields: dict[str, int] = {}
    for name, (offset, width, status) in _MEASURE_FIELDS.items():
        if name in ("skip", "scans") and not streaming:
            continue
        try:
            fields[name] = decimal(cmd.params[offset:offset + width])
        except ValueError:
            raise ScipStatus(status) from None
    if not amin <= fields["start"] <= amax:
        raise ScipStatus("01")
    if fields["end"] > amax:
        raise ScipStatus("04")
    if fields["end"] < fields["start"]:
        raise ScipStatus("05")
    return Measure(cmd.name, fields["start"], fields["end"], fields["cluster"],
                   fields.get("skip", 0), fields.get("scans", 0))


class CommandDecoder(StreamDecoder[Command]):
    """Host bytes -> commands. SCIP ends a command with LF (CR accepted too); empty lines are ignored.
    Holds at most MAX_LINE bytes; garbage without an LF runs into the next line, so RESYNC = MAX_LINE + 1."""

    MAX_LINE = 64  # longer than any command: a runaway line is garbage
    MAX_PENDING = MAX_LINE
    RESYNC = MAX_LINE + 1

    def _decode(self, buf: bytearray) -> list[Command]:
        out: list[Command] = []
        while True:
            ends = [i for i in (buf.find(b"\n"), buf.find(b"\r")) if i >= 0]
            if not ends:
                if len(buf) > self.MAX_LINE:
                    self._drop(buf, len(buf))
                    self.stats.malformed += 1
                return out
            end = min(ends)
            line = bytes(buf[:end])
            if not line:
                self._drop(buf, 1)
            elif len(line) > self.MAX_LINE:
                self._drop(buf, end + 1)
                self.stats.malformed += 1
            else:
                self._take(buf, end + 1)
                out.append(parse_command(line))


# ---------------------------------------------------------------- sensor -> host

def encode_reply(echo: bytes, status: str, lines: Iterable[bytes] = ()) -> bytes:
    """A whole reply: echo, status with checksum, each data line with its checksum, empty line."""
    parts = [echo, with_checksum(status.encode("ascii")), *(with_checksum(line) for line in lines)]
    return b"\n".join(parts) + b"\n\n"


def encode_info(echo: bytes, items: Sequence[tuple[str, str]]) -> bytes:
    """VV/PP/II: `KEY:VALUE;` + checksum, the checksum taken over `KEY:VALUE` only."""
    lines = []
    for key, value in items:
        body = f"{key}:{value}".encode("ascii")
        lines.append(body + b";" + bytes((checksum(body),)))
    return b"\n".join([echo, with_checksum(b"00"), *lines]) + b"\n\n"


def encode_scan(echo: bytes, status: str, timestamp_ms: int, values: NDArray[np.integer] | Sequence[int],
                nchars: int) -> bytes:
    stamp = encode_int(timestamp_ms % TIMESTAMP_MODULUS, 4)
    return encode_reply(echo, status, [stamp, *data_block(encode_values(values, nchars))])


@dataclass(frozen=True)
class Reply:
    """A reply without measurement data. `lines` are the data lines without their checksums (and, for
    VV/PP/II, without the `;` before it)."""

    echo: str
    status: str
    lines: tuple[bytes, ...] = ()

    @property
    def command(self) -> str:
        return parse_command(self.echo.encode("latin-1")).name

    def info(self) -> dict[str, str]:
        """VV/PP/II lines as a dict."""
        out = {}
        for line in self.lines:
            key, _, value = line.decode("latin-1").partition(":")
            out[key] = value
        return out


@dataclass(frozen=True)
class Scan:
    """One scan of GD/GS/MD/MS data. `remaining` is the count of scans still to come (MD/MS)."""

    echo: str
    status: str
    measure: Measure
    remaining: int
    timestamp_ms: int
    values: NDArray[np.uint32]


_ECHO = re.compile(rb"%ST|SCIP2\.0|VV|PP|II|BM|QT|RS|RT|TM|GD|GS|MD|MS|RB|HS|CR|SS")
_PRINTABLE = re.compile(rb"[\x20-\x7e]*\Z")
_ANY_ECHO = re.compile(rb"%?[A-Z]{2}[\x20-\x7e]*\Z")
# GD/GS: ssss eeee cc; MD/MS: ssss eeee cc s nn
_MEASURE_ECHO = {
    name: re.compile(rb"%b\d{%d}(;[\x20-\x7e]*)?\Z" % (name.encode(), 13 if name[0] == "M" else 10))
    for name in MEASURE_COMMANDS}


def _find_echo(line: bytes) -> int:
    """Where an echo starts in `line` (garbage may precede it), or -1."""
    for m in _ECHO.finditer(line):
        rest = line[m.start():]
        pattern = _MEASURE_ECHO.get(m.group().decode())
        if pattern.match(rest) if pattern else _PRINTABLE.match(rest):
            return m.start()
    return 0 if _ANY_ECHO.match(line) and not _ECHO.match(line) else -1  # a command not in the list


_MEASURE_NAMES = {name.encode() for name in MEASURE_COMMANDS}
_FULL = LINE_CHARS + 2  # a full data line: 64 characters, checksum, LF


def _whole_scan(echo: bytes, status: str, lines: list[bytes]) -> Scan | None:
    """A scan whose lines are all well formed, checked with a few array operations; None otherwise."""
    if len(lines) < 2 or len(lines[0]) != 5 or lines[0][4] != checksum(lines[0][:4]):
        return None
    last = lines[-1]
    if not 2 <= len(last) <= LINE_CHARS + 1 or last[-1] != checksum(last[:-1]):
        return None
    full = b"\n".join(lines[1:-1]) + b"\n" if len(lines) > 2 else b""
    a = np.frombuffer(full, dtype=np.uint8)
    if a.size % _FULL:
        return None
    a = a.reshape(-1, _FULL)
    if a.size and ((a[:, -1] != 0x0A).any() or (((a[:, :LINE_CHARS].sum(axis=1) & 0x3F) + 0x30)
                                               != a[:, LINE_CHARS]).any()):
        return None  # LFs in the right places prove every line has 64 characters
    try:
        cmd = parse_command(echo)
        m = parse_measure(cmd, 0, MAX_STEP)
        stamp = decode_int(lines[0][:4])
        values = decode_values(a[:, :LINE_CHARS].tobytes() + last[:-1], m.nchars)
    except ValueError:
        return None
    if len(values) != m.count:
        return None
    remaining = int(cmd.params[11:13]) if m.streaming else 0
    return Scan(echo.decode("ascii"), status, m, remaining, stamp, values)


def _status_ok(line: bytes) -> bool:
    """Two ASCII letters or digits and their checksum (bytes.isalnum() is ASCII only)."""
    return len(line) == 3 and line[:2].isalnum() and line[2] == checksum(line[:2])


class ReplyDecoder(StreamDecoder["Reply | Scan"]):
    """Sensor bytes -> replies and scans. A reply ends at an empty line; inside it, a line that fails its
    checksum drops the reply (and is looked at again as a possible echo, in case the empty line was
    lost); lines before an echo are garbage. Counts: bad_checksum, malformed, dropped_bytes.

    Holds at most MAX_PENDING = MAX_REPLY bytes (the longest reply: steps 0..9999 in 3-character
    values); RESYNC = MAX_REPLY: garbage can run into the first reply after it, never further."""

    MAX_PENDING = MAX_REPLY
    RESYNC = MAX_REPLY

    def _decode(self, buf: bytearray) -> list[Reply | Scan]:
        out: list[Reply | Scan] = []
        while True:
            end = buf.find(b"\n\n")
            if end < 0:
                return out
            block = bytes(buf[:end])
            del buf[:end + 2]
            dropped, frames = self.stats.dropped_bytes, len(out)
            self._block(block.split(b"\n"), out)
            if len(out) > frames:  # what of the block was not dropped is the frame
                self.stats.frame_bytes += end + 2 - (self.stats.dropped_bytes - dropped)

    def _block(self, lines: list[bytes], out: list[Reply | Scan]) -> None:
        i = 0
        n = len(lines)
        while i < n:
            line = lines[i]
            at = _find_echo(line)
            if at < 0 or i + 1 >= n or not _status_ok(lines[i + 1]):
                self.stats.dropped_bytes += len(line) + 1
                i += 1
                continue
            if at:
                self.stats.dropped_bytes += at
            echo = line[at:]
            status = lines[i + 1][:2].decode("ascii")
            if echo[:2] in _MEASURE_NAMES and status in ("00", "99"):
                scan = _whole_scan(echo, status, lines[i + 2:])
                if scan is not None:  # the common case, checked in bulk; anything odd goes line by line
                    out.append(scan)
                    return
            info = echo[:2].decode("latin-1") in INFO_COMMANDS
            j = i + 2
            data: list[bytes] = []
            while j < n:
                d = lines[j]
                ok = (len(d) >= 3 and d[-2:-1] == b";" and d[-1] == checksum(d[:-2])) if info else (
                    len(d) >= 2 and d[-1] == checksum(d[:-1]))
                if not ok:
                    break
                data.append(d[:-2] if info else d[:-1])
                j += 1
            if j < n:  # a line failed its checksum: the reply is lost; that line may start the next one
                self.stats.bad_checksum += 1
                self.stats.dropped_bytes += sum(len(x) + 1 for x in lines[i:j]) - at  # `at`: counted above
                i = j
                continue
            frame = self._frame(echo, status, data)
            size = sum(len(x) + 1 for x in lines[i:]) + 1 - at
            if frame is None:
                self.stats.malformed += 1
                self.stats.dropped_bytes += size
            else:
                out.append(frame)
            return
        self.stats.dropped_bytes += 1  # the block's empty line, with nothing to end

    def _frame(self, echo: bytes, status: str, data: list[bytes]) -> Reply | Scan | None:
        text = echo.decode("ascii")
        name = text[:2]
        if name in MEASURE_COMMANDS and data and status in ("00", "99"):
            try:
                cmd = parse_command(echo)
                m = parse_measure(cmd, 0, MAX_STEP)
                remaining = int(cmd.params[11:13]) if m.streaming else 0
                stamp = decode_int(data[0]) if len(data[0]) == 4 else -1
                values = decode_values(b"".join(data[1:]), m.nchars)
            except ValueError:
                return None
            if stamp < 0 or len(values) != m.count or any(len(d) != LINE_CHARS for d in data[1:-1]):
                return None
            return Scan(text, status, m, remaining, stamp, values)
        return Reply(text, status, tuple(data))
