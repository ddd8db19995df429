"""Virtual serial ports: pty pairs in raw mode. The emulator holds the master, the core opens the slave."""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import struct
import termios
import tty
from pathlib import Path
from typing import TYPE_CHECKING

from hil.delivery.sink import SinkSpec
from hil.ports.port import Port

if TYPE_CHECKING:  # a transport is handed its worker; it never starts one
    from hil.delivery.process import DeliveryProcess, Outlet


class LinkError(OSError):
    """The symlink to a pty could not be made; says where and why."""


class PtyPort(Port):
    """One pty pair. `slave_path` is what a host opens as its serial port.

    The harness keeps its own handle on the slave open so the master never sees EIO while no host is
    attached; output written then waits in the kernel's buffer like bytes in a UART's FIFO.
    """

    POLL_BEFORE_READ = True

    def __init__(self, link: str | Path | None = None) -> None:
        super().__init__()
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave, termios.TCSANOW)
        attrs = termios.tcgetattr(self._slave)
        attrs[3] &= ~termios.ECHO
        termios.tcsetattr(self._slave, termios.TCSANOW, attrs)
        os.set_blocking(self.master, False)
        self.slave_path = os.ttyname(self._slave)
        self.link: Path | None = None
        self.outlet: Outlet | None = None  # real time: a delivery worker writes the output
        if link is not None:
            try:
                self.make_link(link)
            except LinkError:
                self.close()
                raise

    def make_link(self, link: str | Path) -> None:
        """Make `link` a symlink to the slave. An old symlink there (a previous run's) is replaced;
        anything else is refused, never deleted."""
        p = Path(link)
        if p.is_symlink():
            p.unlink()
        try:
            p.symlink_to(self.slave_path)
        except FileExistsError:
            raise LinkError(f"{p}: exists and is not a symlink: it is left alone") from None
        except OSError as exc:
            raise LinkError(f"{p}: cannot make a symlink there: {exc.strerror or exc}") from None
        self.link = p

    def fileno(self) -> int:
        return self.master

    def read(self, limit: int = 65536) -> bytes:
        """Whatever the host has sent so far (never blocks)."""
        try:
            return os.read(self.master, limit)
        except BlockingIOError:
            return b""
        except OSError as exc:
            if exc.errno == errno.EIO:
                return b""
            raise

    def unread(self) -> int:
        """Bytes written that the host has not read yet (in the slave's input queue). The kernel moves
        written bytes there a moment after `write`, so a caller waits a little before trusting a 0."""
        try:
            return int(struct.unpack("i", fcntl.ioctl(self._slave, termios.FIONREAD, b"\0" * 4))[0])
        except OSError:
            return 0

    def write(self, data: bytes) -> int:
        """Send without blocking; what the pty cannot take now is lost and counted, as on a real line."""
        try:
            n = os.write(self.master, data)
        except BlockingIOError:
            n = 0
        self.tx_dropped += len(data) - n
        return n

    def deliver_by(self, worker: DeliveryProcess) -> Outlet:
        """From now on `worker` writes this port's output, as `write` does (a host sees the line hang up
        only once both have closed the master)."""
        self.outlet = worker.outlet(SinkSpec(self.slave_path), self.master, self)
        return self.outlet

    def close(self) -> None:
        if self.outlet is not None:
            self.outlet.close()
        if self.link is not None:
            with contextlib.suppress(FileNotFoundError):
                self.link.unlink()
            self.link = None
        for fd in (self.master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)
