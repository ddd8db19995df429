"""The device's end of a transport (a pty, a TCP listener, the Kinect's Unix socket): the one contract
the rig's links, the start-up rule and the bench runners use, as pyserial's SerialBase is for its ports.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, ClassVar, Self

if TYPE_CHECKING:  # a port is handed its worker; it never starts one
    from hil.delivery.process import DeliveryProcess, Outlet


class Port(ABC):
    # a read finds bytes exactly when fileno() polls readable (a pty's master), so the rig's loop reads it
    # only then; False where a read does more (accepts a host, sends what waits: the sockets)
    POLL_BEFORE_READ: ClassVar[bool] = False

    def __init__(self) -> None:
        self.tx_dropped = 0  # bytes the device sent that no host took (an overrun, no host connected)

    @abstractmethod
    def fileno(self) -> int:
        """What to wait on for the host's bytes (select/poll)."""

    @abstractmethod
    def read(self, limit: int = 65536) -> bytes:
        """What the host has sent (b"" if nothing); never blocks."""

    @abstractmethod
    def write(self, data: bytes) -> int:
        """Send the device's bytes now; what cannot be sent is counted in `tx_dropped`."""

    @abstractmethod
    def unread(self) -> int:
        """Bytes written that the host has not read yet."""

    @abstractmethod
    def deliver_by(self, worker: DeliveryProcess) -> Outlet:
        """Real time: hand the write end to a delivery worker, which writes as `write` would."""

    @abstractmethod
    def close(self) -> None: ...

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
