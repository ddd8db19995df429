"""A real CAN bus the rig does not drive, joined as a listener so its frames are recorded.

Only for buses several processes can share (socketcan, socketcand, python-can's virtual bus): an slcan
adapter is a serial port that the core alone opens. A real bus has no harness time: each frame is
recorded at the rig's time of reception, without a wire time, on the rig's one bus topic (/can/can0).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import can

from hil.recording.writer import Records

SHARED = ("socketcan", "socketcand", "virtual")


class BusListener:
    def __init__(self, options: dict[str, Any], recorder: Records, clock: Callable[[], float]) -> None:
        self.bus = can.Bus(**options)
        self.recorder, self.clock = recorder, clock
        self.received = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="bus-listener", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self.bus.recv(timeout=0.05)
            if msg is None:
                continue
            self.received += 1
            self.recorder.can(self.clock(), msg.arbitration_id, bytes(msg.data),
                              is_extended_id=msg.is_extended_id,
                              is_remote_frame=msg.is_remote_frame, is_error_frame=msg.is_error_frame,
                              dlc=msg.dlc)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.bus.shutdown()
