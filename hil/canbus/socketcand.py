"""The socketcand text protocol, the hub's side: a client's byte stream cut into commands in bounded
memory, `send` parsed and checked, and the hub's answers.

A command is `< ... >`. Bytes outside one are dropped (socketcand ignores them too) and counted; a `<`
with no `>` within MAX_COMMAND bytes is dropped whole, so a client never makes the hub hold more than
that. A refused command is answered in socketcand's own error form, `< error TEXT >`.
"""

from __future__ import annotations

import re

MAX_COMMAND = 128  # bytes from "<" to ">"; the longest valid one (an extended 8-byte send) has 47
STANDARD_MAX, EXTENDED_MAX = 0x7FF, 0x1FFFFFFF

_HEX = re.compile(r"[0-9A-Fa-f]+")  # no sign, no 0x, no underscores: what int(s, 16) would also take


class Refused(ValueError):
    """A command the hub will not carry out; str() is the reason sent back to the client."""


def parse_send(body: str) -> tuple[int, bool, bytes]:
    """`send ID DLC B0 B1 ...` (hex; an ID of more than 3 digits is extended) -> (id, extended, data)."""
    parts = body.split()
    if len(parts) < 3 or parts[0] != "send":
        raise Refused("malformed send")
    ident, dlc_text, octets = parts[1], parts[2], parts[3:]
    if not _HEX.fullmatch(ident) or len(ident) > 8:
        raise Refused("malformed identifier")
    can_id, extended = int(ident, 16), len(ident) > 3
    if can_id > (EXTENDED_MAX if extended else STANDARD_MAX):
        raise Refused("identifier out of range")
    if not _HEX.fullmatch(dlc_text) or len(dlc_text) > 1 or int(dlc_text, 16) > 8:
        raise Refused("malformed data length")
    if any(not _HEX.fullmatch(o) or len(o) > 2 for o in octets):
        raise Refused("malformed data byte")
    if len(octets) != int(dlc_text, 16):
        raise Refused("data length does not match the data")
    return can_id, extended, bytes(int(o, 16) for o in octets)


class CommandReader:
    """Cuts a client's stream into command bodies (the text between `<` and `>`, stripped)."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.garbage_bytes = 0  # dropped: outside any command, or in one longer than MAX_COMMAND

    @property
    def pending(self) -> int:
        """Bytes of a command begun and not yet ended."""
        return len(self._buf)

    def feed(self, chunk: bytes) -> list[str]:
        buf = self._buf
        buf += chunk
        out: list[str] = []
        while buf:
            start = buf.find(b"<")
            if start < 0:
                self._drop(len(buf))
                break
            if start:
                self._drop(start)
            end = buf.find(b">", 1, MAX_COMMAND)
            restart = buf.find(b"<", 1, end if end > 0 else MAX_COMMAND)
            if restart > 0:  # a new command began before this one ended: this one was garbage
                self._drop(restart)
                continue
            if end < 0:
                if len(buf) >= MAX_COMMAND:
                    self._drop(MAX_COMMAND)  # its rest, up to the next "<", goes the same way
                    continue
                break
            out.append(buf[1:end].decode("ascii", "replace").strip())
            del buf[:end + 1]
        return out

    def _drop(self, n: int) -> None:
        del self._buf[:n]
        self.garbage_bytes += n


def frame_text(can_id: int, extended: bool, t: float, data: bytes) -> str:
    ident = f"{can_id:08X}" if extended else f"{can_id:03X}"
    return f"< frame {ident} {t:.6f} {data.hex()} >"


def error_frame_text(t: float) -> str:
    """An error frame as socketcand reports one (python-can makes an error Message of it)."""
    return f"< error 20000000 {t:.6f} >"


def refusal(reason: str) -> bytes:
    return f"< error {reason} >".encode("ascii")
