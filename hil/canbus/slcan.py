"""The device side of a USB-CAN adapter speaking slcan (Lawicel ASCII) on a pty, bridged to a CAN bus.

A host opens the pty with python-can's `slcan` interface, exactly as it would open a real adapter's
/dev/ttyACM0; the adapter joins any python-can bus (the hub, for the harness). Commands: O/L/C open,
listen-only, close; Sn bitrate; t/T send; V/N/F version, serial number, status flags. Frames from the bus
reach the host only while the channel is open, as on the real adapter.
"""

from __future__ import annotations

import re
import select
import threading
from typing import Any

import can

from hil.ports.pty import PtyPort

OK, ERROR = b"\r", b"\a"
MAX_LINE = 64  # longer than any command: garbage, dropped
BITRATES = {"0": 10_000, "1": 20_000, "2": 50_000, "3": 100_000, "4": 125_000, "5": 250_000,
            "6": 500_000, "7": 800_000, "8": 1_000_000}


def encode_frame(msg: can.Message) -> bytes:
    """A received frame as the adapter reports it: tIIIL<data> or TIIIIIIIIL<data>, then CR."""
    head = f"T{msg.arbitration_id:08X}" if msg.is_extended_id else f"t{msg.arbitration_id:03X}"
    return f"{head}{msg.dlc}{bytes(msg.data).hex().upper()}\r".encode("ascii")


_SEND = re.compile(r"t([0-9A-Fa-f]{3})([0-8])((?:[0-9A-Fa-f]{2})*)"
                   r"|T([0-9A-Fa-f]{8})([0-8])((?:[0-9A-Fa-f]{2})*)")


def decode_send(line: str) -> can.Message:
    """t/T command -> frame to send; ValueError if malformed (hex digits only: int() would also take a
    sign, spaces or underscores, and a negative ID would reach the bus masked to another one)."""
    m = _SEND.fullmatch(line)
    if m is None:
        raise ValueError(line)
    extended = m.group(4) is not None
    ident, dlc, payload = m.groups()[3:] if extended else m.groups()[:3]
    can_id = int(ident, 16)
    if len(payload) != 2 * int(dlc) or can_id > (0x1FFFFFFF if extended else 0x7FF):
        raise ValueError(line)
    return can.Message(arbitration_id=can_id, data=bytes.fromhex(payload), is_extended_id=extended)


class SlcanAdapter:
    def __init__(self, bus_options: dict[str, Any], link: str | None = None) -> None:
        self.port = PtyPort(link)
        self.bus = can.Bus(**bus_options)
        self.open = False
        self.listen_only = False
        self.bitrate: int | None = None
        self.bus_errors = 0  # error frames seen on the bus (reported by F, bit 7)
        self.dropped_closed = 0  # bus frames that arrived while the channel was closed
        self.bad_commands = 0
        self.garbage_bytes = 0
        self._buf = bytearray()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._threads = [threading.Thread(target=self._host_loop, daemon=True),
                         threading.Thread(target=self._bus_loop, daemon=True)]

    def __enter__(self) -> SlcanAdapter:
        for t in self._threads:
            t.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            if t.is_alive():
                t.join(2)
        self.bus.shutdown()
        self.port.close()

    def _reply(self, data: bytes) -> None:
        with self._lock:
            self.port.write(data)

    def _host_loop(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.port.fileno()], [], [], 0.05)
            if ready:
                self.feed(self.port.read())

    def feed(self, data: bytes) -> None:
        self._buf += data
        while True:
            end = self._buf.find(b"\r")
            if end < 0:
                if len(self._buf) > MAX_LINE:
                    self.garbage_bytes += len(self._buf)
                    self._buf.clear()
                return
            line = self._buf[:end].decode("ascii", "replace")
            del self._buf[:end + 1]
            self._reply(self._command(line.strip("\n")))

    def _command(self, line: str) -> bytes:
        if not line:
            return OK  # python-can sends an empty command to flush the adapter's parser
        c = line[0]
        try:
            if c in "tT":
                if not self.open or self.listen_only:
                    raise ValueError("channel closed")
                self.bus.send(decode_send(line))
                return b"z\r" if c == "t" else b"Z\r"
            if c in "OL" and len(line) == 1:
                self.open, self.listen_only = True, c == "L"
                return OK
            if c == "C" and len(line) == 1:
                self.open = False
                return OK
            if c == "S" and line[1:] in BITRATES and not self.open:
                self.bitrate = BITRATES[line[1:]]
                return OK
            if line == "V":
                return b"V1013\r"
            if line == "N":
                return b"NLH01\r"
            if line == "F":
                return f"F{0x80 if self.bus_errors else 0:02X}\r".encode()
        except (ValueError, IndexError, can.CanError):
            pass
        self.bad_commands += 1
        return ERROR

    def _bus_loop(self) -> None:
        while not self._stop.is_set():
            msg = self.bus.recv(0.05)
            if msg is None:
                continue
            if msg.is_error_frame:
                self.bus_errors += 1
            elif not self.open:
                self.dropped_closed += 1
            else:
                self._reply(encode_frame(msg))
