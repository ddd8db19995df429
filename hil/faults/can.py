"""Faults on the CAN bus and in the drives, acted out by the hub (the wire) and the drive emulators
(the drive's own firmware), never by the core.

- can.drop / can.corrupt: frames with a COB-ID (`id`, -1: every frame) lost, or destroyed by a CRC error
  (the receivers see an error frame), each with probability `p`, for the fault's duration;
- can.delay: such frames enter arbitration `seconds` late;
- can.busoff: a drive's CAN controller goes bus-off (it neither sends nor receives: its heartbeat stops);
- drive.heartbeat: a drive's heartbeat frames (0x700 + node) lost while it goes on working;
- drive.emcy: a drive trips a fault of its own (over-current or following error), sends its EMCY and
  latches the fault, as its firmware would."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from hil.canbus.hub import CanHub, Corrupt, Delay, Drop, FaultRule, NodeState
from hil.canbus.hub import Fault as HubFault
from hil.faults.fault import Fault
from hil.faults.kind import FaultKind, Param

SIDES = ("left", "right")
EMCY_CODES = {"over_current": 0x2310, "following_error": 0x8611}  # CiA 402's error codes
HEARTBEAT = 0x700

_ID = Param("id", -1, -1, 0x7FF, help="COB-ID, -1 for every frame")
_P = Param("p", 1.0, 0.0, 1.0, help="probability per frame")
KINDS = [
    FaultKind("can.drop", "frames lost on the bus", ("bus",), (_ID, _P), needs_duration=True),
    FaultKind("can.corrupt", "frames destroyed by a CRC error (receivers see an error frame)", ("bus",),
              (_ID, _P), needs_duration=True),
    FaultKind("can.delay", "frames enter arbitration late", ("bus",),
              (_ID, Param("seconds", 0.05, 0.0, 10.0)), needs_duration=True),
    FaultKind("can.busoff", "a drive's CAN controller bus-off: it neither sends nor receives", SIDES,
              needs_duration=True),
    FaultKind("drive.heartbeat", "a drive's heartbeat lost; the drive goes on working", SIDES,
              needs_duration=True),
    FaultKind("drive.emcy", "a drive trips a fault of its own and latches it", SIDES,
              (Param("code", "over_current", choices=tuple(EMCY_CODES)),)),
]


class FaultingDrive(Protocol):
    def inject_fault(self, code: int) -> None: ...


@dataclass(frozen=True)
class DriveOnBus:
    node_id: int
    client: int  # its client number on the hub
    drive: FaultingDrive


class CanFaults:
    """Starts and ends the CAN and drive faults on one hub with its two drives (`drives` by side)."""

    def __init__(self, hub: CanHub, drives: Mapping[str, DriveOnBus], rng: np.random.Generator) -> None:
        self.hub, self.drives, self.rng = hub, drives, rng
        self._rules: dict[int, FaultRule] = {}  # id(fault) -> its hub rule

    def _match(self, can_id: int, p: float) -> Any:
        rng = self.rng

        def match(_sender: int, cid: int, _data: bytes) -> bool:
            return (can_id < 0 or cid == can_id) and (p >= 1.0 or bool(rng.random() < p))
        return match

    def start(self, f: Fault) -> None:
        k, prm = f.kind, f.params
        if k in ("can.drop", "can.corrupt", "can.delay"):
            what: HubFault = (Drop() if k == "can.drop" else Corrupt() if k == "can.corrupt"
                              else Delay(float(prm["seconds"])))
            p = float(prm.get("p", 1.0))
            self._rules[id(f)] = self.hub.add_fault(what, self._match(int(prm["id"]), p), count=None)
        elif k == "drive.heartbeat":
            self._rules[id(f)] = self.hub.add_fault(
                Drop(), self._match(HEARTBEAT + self.drives[f.target].node_id, 1.0), count=None)
        elif k == "can.busoff":
            self.hub.set_node_state(self.drives[f.target].client, NodeState.BUS_OFF)
        elif k == "drive.emcy":
            self.drives[f.target].drive.inject_fault(EMCY_CODES[str(prm["code"])])
        else:
            raise KeyError(f"not a CAN fault: {k}")

    def end(self, f: Fault) -> None:
        if f.kind == "can.busoff":
            # a controller recovers from bus-off after 128 x 11 recessive bits, then is error-active
            self.hub.set_node_state(self.drives[f.target].client, NodeState.ERROR_ACTIVE)
        elif (rule := self._rules.pop(id(f), None)) is not None:
            self.hub.remove_fault(rule)
