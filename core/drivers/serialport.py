"""Opening a serial port by path or pyserial URL, as named in the core's configuration."""

from __future__ import annotations

from typing import Protocol

import serial

from core.config import Section
from core.drivers.errors import DeviceError

BAUDRATES = (50, 4_000_000)  # bit/s: what UARTs and USB-serial bridges run at
MAX_REPLY_READS = 10_000  # port reads to wait for a reply: at most minutes, not forever


class SerialLike(Protocol):
    """What a driver needs of its port: pyserial's Serial and every serial_for_url port provide it."""

    @property
    def in_waiting(self) -> int: ...
    def read(self, size: int = 1) -> bytes: ...
    def write(self, data: bytes, /) -> int | None: ...
    def close(self) -> None: ...
    def reset_input_buffer(self) -> None: ...


def baudrate_from(sec: Section, default: int) -> int:
    return sec.integer("baudrate", default, min=BAUDRATES[0], max=BAUDRATES[1])


def read_timeout_from(sec: Section, default: float) -> float:
    """s, each port read: a silent device is noticed within a second."""
    return sec.number("read_timeout", default, min=0.001, max=1.0)


class PortError(DeviceError, OSError):
    """A configured port could not be opened; names the configuration key."""


def open_port(url: str, baudrate: int, *, key: str = "port", timeout: float = 0.05) -> serial.SerialBase:
    """Open `url` (a device path, or any pyserial URL such as socket://127.0.0.1:10940) in raw 8N1.

    The timeout bounds each read so a driver's loop can notice a silent device.
    """
    try:
        port = serial.serial_for_url(url, baudrate=baudrate, timeout=timeout, write_timeout=1.0)
    except (serial.SerialException, ValueError) as exc:
        raise PortError(f"{key} = {url!r}: cannot open: {exc}") from exc
    return port


def read_some(port: SerialLike) -> bytes | None:
    """What the port holds now, else waits up to its timeout for a byte; None if the port failed
    (unplugged USB adapter, closed pty), so a driver's read loop can count it instead of raising."""
    try:
        return port.read(max(1, port.in_waiting))
    except (serial.SerialException, OSError):
        return None


def read_ready(port: SerialLike, limit: int) -> bytes:
    """What has arrived (up to `limit`), else the first byte within the port's timeout: a tty says how
    much it holds, and a read of more would hold what came until the timeout. pyserial's socket://
    port only says whether it holds anything, so there a read of `limit` waits out its timeout."""
    if isinstance(port, serial.Serial) and port.is_open:  # a closed one raises in read, as it should
        return bytes(port.read(min(limit, max(1, port.in_waiting))))
    return port.read(limit)


def discard_input(port: SerialLike) -> int:
    """Drop what piled up in the port's input while the host was busy elsewhere (a device streams from
    power-on): behind a full buffer the reply to the next request would be lost. Returns the bytes dropped."""
    try:
        n = port.in_waiting
        port.reset_input_buffer()
    except (serial.SerialException, OSError):
        return 0
    return n
