"""The Hagisonic StarGazer's ASCII protocol (StarGazer guides 02.0904.16 and 03.1008.11). Pure codec.

Every message is STX `~`, a kind character, text, ETX `` ` ``:
  `~@Param``        read a parameter          `~$Param|Data``  its value
  `~#Param|Data``   write (committed by SetEnd)  `~#Command``   a command
  `~!...``          acknowledgement: the command's text with `#`/`@` replaced by `!`
  `~*Msg[|Data]``   message (DeadZone, MAPID|id)   `~^...``  a result (a pose)
A pose is `~^I<id>|angle|x|y|z``: angle in degrees, x, y, z in cm. Decision: the angle has the sign the
firmware sends, which both open-source clients (libstargazer, personalrobotics/stargazer) negate to get
the sensor's heading in the landmark's frame; x, y are the sensor's position in the landmark's frame.
`I` = normal calculation, `F` = map building, `Z` = height calculation.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from core.protocols.stream import StreamDecoder

STX = ord("~")
ETX = ord("`")
KINDS = "@#!$*^"  # read, write/command, ack, read reply, message, result
MAX_MESSAGE = 80  # bytes from STX to ETX: longer than any message, so a longer frame is garbage
MAX_ANGLE = 360.0  # degrees: the firmware sends -180..180; anything outside a turn is not an angle
_TEXT = re.compile(rb"[\x21-\x7e]*\Z")  # no spaces or control characters inside a message


@dataclass(frozen=True)
class Message:
    """One message other than a pose: kind (one of KINDS), name, and the `|`-separated fields."""

    kind: str
    name: str
    fields: tuple[str, ...] = ()

    def encode(self) -> bytes:
        return b"~" + "|".join((self.kind + self.name, *self.fields)).encode("ascii") + b"`"

    def ack(self) -> Message:
        """The acknowledgement the sensor sends for this read, write or command."""
        return Message("!", self.name, self.fields)


@dataclass(frozen=True)
class Pose:
    """A result: the landmark seen and the sensor's pose against it, in the firmware's units."""

    marker_id: int
    angle_deg: float
    x_cm: float
    y_cm: float
    z_cm: float
    mode: str = "I"  # I calculation, F map building, Z height calculation

    def encode(self) -> bytes:
        return (f"~^{self.mode}{self.marker_id}|{self.angle_deg:+.2f}|{self.x_cm:+.2f}|{self.y_cm:+.2f}"
                f"|{self.z_cm:.2f}`").encode("ascii")


def read(param: str) -> bytes:
    return Message("@", param).encode()


def write(param: str, value: str) -> bytes:
    return Message("#", param, (value,)).encode()


def command(name: str) -> bytes:
    return Message("#", name).encode()


DEAD_ZONE = Message("*", "DeadZone")
PARAMETER_UPDATE = Message("!", "ParameterUpdate")
_NUMBER = re.compile(r"[+-]?[0-9]{1,6}(\.[0-9]{1,6})?\Z")  # cm or degrees: 6 digits are 10 km


def parse(body: bytes) -> Message | Pose | None:
    """The text between STX and ETX as a message or pose; None if it is not one."""
    if not body or not _TEXT.match(body):
        return None
    text = body.decode("ascii")
    kind, rest = text[0], text[1:]
    if kind not in KINDS or not rest:
        return None
    parts = rest.split("|")
    if kind != "^":
        return Message(kind, parts[0], tuple(parts[1:]))
    mode, ident = parts[0][:1], parts[0][1:]
    if mode not in "IFZ" or len(parts) != 5 or not ident.isdigit():
        return None
    if not all(_NUMBER.match(p) for p in parts[1:]):
        return None
    angle, x, y, z = (float(p) for p in parts[1:])
    if abs(angle) > MAX_ANGLE:
        return None
    return Pose(int(ident), angle, x, y, z, mode)


class StarGazerDecoder(StreamDecoder["Message | Pose"]):
    """Bytes -> messages and poses, in either direction. Resynchronises on STX; counts what it drops.
    Holds at most MAX_MESSAGE bytes, and a frame longer than that is dropped however it arrives; a new
    STX ends any garbage, so RESYNC = MAX_MESSAGE + 1 (garbage's last `~` may run into one frame)."""

    MAX_PENDING = MAX_MESSAGE
    RESYNC = MAX_MESSAGE + 1

    def _decode(self, buf: bytearray) -> list[Message | Pose]:
        out: list[Message | Pose] = []
        while buf:
            start = buf.find(b"~")
            if start < 0:
                self._drop(buf, len(buf))
                break
            if start:
                self._drop(buf, start)
            end = buf.find(b"`", 1)
            restart = buf.find(b"~", 1)
            if restart > 0 and (end < 0 or restart < end):  # a new STX before this frame ended
                self._drop(buf, restart)
                self.stats.malformed += 1
                continue
            if end < 0:
                if len(buf) > MAX_MESSAGE:
                    self._drop(buf, len(buf))
                    self.stats.malformed += 1
                break
            frame = parse(bytes(buf[1:end])) if end < MAX_MESSAGE else None
            if frame is None:
                self._drop(buf, end + 1)
                self.stats.malformed += 1
            else:
                self._take(buf, end + 1)
                out.append(frame)
        return out
