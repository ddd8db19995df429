"""Client of one CiA 402 drive over CANopen (the `canopen` library, bus injected), for cyclic velocity.

Written for any CiA 402 drive that has the objects of its EDS: it configures the drive as CiA 301/402
say (PDO maps by SDO, heartbeat producer, mode), never relying on the drive's defaults.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import canopen

from core.drivers.errors import DeviceError

CSV = 9  # cyclic synchronous velocity

# statusword (mask, value) per CiA 402 state
STATES = (
    ("NOT READY TO SWITCH ON", 0x4F, 0x00),
    ("SWITCH ON DISABLED", 0x4F, 0x40),
    ("READY TO SWITCH ON", 0x6F, 0x21),
    ("SWITCHED ON", 0x6F, 0x23),
    ("OPERATION ENABLED", 0x6F, 0x27),
    ("QUICK STOP ACTIVE", 0x6F, 0x07),
    ("FAULT REACTION ACTIVE", 0x4F, 0x0F),
    ("FAULT", 0x4F, 0x08),
)

SHUTDOWN, SWITCH_ON, ENABLE_OPERATION, QUICK_STOP, FAULT_RESET = 0x06, 0x07, 0x0F, 0x02, 0x80
COMMAND_NAMES = {SHUTDOWN: "shutdown", SWITCH_ON: "switch on", ENABLE_OPERATION: "enable operation",
                 QUICK_STOP: "quick stop", FAULT_RESET: "fault reset", 0x00: "disable voltage"}


def state_name(statusword: int) -> str:
    for name, mask, value in STATES:
        if statusword & mask == value:
            return name
    return f"UNKNOWN (0x{statusword:04X})"


class DriveError(DeviceError):
    """A drive did not do what it was told; the message names the node and the state it was seen in."""


@dataclass(frozen=True)
class Feedback:
    """The last TPDO data of a drive. `stamp` counts the TPDO1 frames received (detects staleness),
    `positions` the TPDO2 frames (position and torque; 0: no position yet)."""

    statusword: int
    velocity: int  # increments/s
    position: int  # increments
    torque: int  # thousandths of rated torque
    stamp: int
    positions: int = 0

    @property
    def state(self) -> str:
        return state_name(self.statusword)


SDO_TIMEOUT = 0.5  # s of wall clock for an SDO reply (canopen sends the request once more after it)


class Cia402Client:
    def __init__(self, network: canopen.Network, node_id: int, eds: str, *,
                 transition_polls: int = 50, sdo_timeout: float = SDO_TIMEOUT) -> None:
        self.node_id = node_id
        self.node: Any = canopen.RemoteNode(node_id, eds)
        self.node.sdo.RESPONSE_TIMEOUT = sdo_timeout
        network.add_node(self.node)
        self.transition_polls = transition_polls  # SDO reads of 0x6041 before a transition is refused
        self._lock = threading.Lock()
        self._positions = threading.Condition(self._lock)  # notified at each TPDO2
        self._feedback = Feedback(0, 0, 0, 0, 0)
        self._heartbeats = 0
        self._bootup = threading.Event()
        self.emcy: list[tuple[int, int]] = []  # (code, register) received, oldest first
        self.node.nmt.add_heartbeat_callback(self._on_heartbeat)
        self.node.emcy.add_callback(self._on_emcy)

    # --- callbacks (the network's notifier thread) ----------------------------------------------------
    def _on_heartbeat(self, state: int) -> None:
        with self._lock:
            self._heartbeats += 1
        if state == 0:
            self._bootup.set()

    def _on_emcy(self, entry: Any) -> None:
        with self._lock:
            self.emcy.append((int(entry.code), int(entry.register)))

    def _on_tpdo1(self, pdo: Any) -> None:
        with self._lock:
            f = self._feedback
            self._feedback = Feedback(int(pdo["Statusword"].raw), int(pdo["Velocity actual value"].raw),
                                      f.position, f.torque, f.stamp + 1, f.positions)

    def _on_tpdo2(self, pdo: Any) -> None:
        with self._lock:
            f = self._feedback
            self._feedback = Feedback(f.statusword, f.velocity, int(pdo["Position actual value"].raw),
                                      int(pdo["Torque actual value"].raw), f.stamp, f.positions + 1)
            self._positions.notify_all()

    @property
    def heartbeats(self) -> int:
        with self._lock:
            return self._heartbeats

    @property
    def feedback(self) -> Feedback:
        with self._lock:
            return self._feedback

    def wait_positions(self, after: int, timeout: float) -> bool:
        """Wait up to `timeout` s (wall clock) for a TPDO2 beyond the `after`-th; whether one came."""
        with self._positions:
            return self._positions.wait_for(lambda: self._feedback.positions > after, timeout)

    def take_emcy(self) -> list[tuple[int, int]]:
        with self._lock:
            out, self.emcy = self.emcy, []
        return out

    # --- start-up (SDO; blocking, bounded by SDO timeouts) --------------------------------------------
    def reset_and_wait_bootup(self, timeout: float = 2.0) -> None:
        """NMT reset communication, then the boot-up message (armed before the reset is sent)."""
        self._bootup.clear()
        self.node.nmt.send_command(0x82)
        if not self._bootup.wait(timeout):
            raise DriveError(f"drive {self.node_id}: no boot-up message within {timeout} s of a reset")

    def check_device_type(self, attempts: int = 3) -> None:
        """0x1000 must name profile 402. Retried: a node that was still booting when it was reset
        answers its power-on boot-up first, then boots once more."""
        for attempt in range(attempts):
            try:
                device_type = int(self.node.sdo[0x1000].raw)
                break
            except canopen.SdoCommunicationError:
                if attempt == attempts - 1:
                    raise DriveError(f"drive {self.node_id}: no SDO answer after boot-up") from None
        if device_type & 0xFFFF != 402:
            raise DriveError(f"drive {self.node_id}: 0x1000 = 0x{device_type:08X} is not a CiA 402 device")

    def configure(self, heartbeat_ms: int, cycle_us: int) -> None:
        """Mode CSV, heartbeat producer, and the PDO maps: RPDO1 = controlword + target velocity,
        TPDO1 = statusword + velocity, TPDO2 = position + torque, all on every SYNC; the rest off. The
        SYNC's period (0x1006) and, should it stop (the core gone, the bus or the drive's controller
        off), the drive's own reaction (0x6007): its fault, so that it stops without a command."""
        self.check_device_type()
        sdo = self.node.sdo
        sdo[0x1017].raw = heartbeat_ms
        sdo[0x1006].raw = cycle_us
        sdo[0x6007].raw = 1  # abort connection: fault (a person resets it, as after any drive fault)
        sdo[0x605A].raw = 2  # quick stop on the quick-stop ramp, then SWITCH ON DISABLED
        sdo[0x6060].raw = CSV
        shown = int(sdo[0x6061].raw)
        if shown != CSV:
            raise DriveError(f"drive {self.node_id}: mode {CSV} (CSV) requested, 0x6061 shows {shown}")
        plan: list[tuple[Any, list[int]]] = [
            (self.node.rpdo[1], [0x6040, 0x60FF]),
            (self.node.tpdo[1], [0x6041, 0x606C]),
            (self.node.tpdo[2], [0x6064, 0x6077]),
        ]
        for pdo in (*self.node.rpdo.map.values(), *self.node.tpdo.map.values()):
            pdo.read(from_od=True)
            pdo.clear()
            pdo.enabled = False
        for pdo, objects in plan:
            for index in objects:
                pdo.add_variable(index)
            pdo.trans_type = 1
            pdo.enabled = True
        for pdo in (*self.node.rpdo.map.values(), *self.node.tpdo.map.values()):
            pdo.save()
        self.node.tpdo[1].add_callback(self._on_tpdo1)
        self.node.tpdo[2].add_callback(self._on_tpdo2)

    def start(self) -> None:
        self.node.nmt.state = "OPERATIONAL"

    def statusword(self) -> int:
        return int(self.node.sdo[0x6041].raw)

    def command(self, controlword: int, expect: str) -> None:
        """Write a controlword by SDO and poll 0x6041 until the drive is in `expect`, else DriveError."""
        self.node.sdo[0x6040].raw = controlword
        sw = 0
        for _ in range(self.transition_polls):
            sw = self.statusword()
            if state_name(sw) == expect:
                return
        raise DriveError(f"drive {self.node_id}: '{COMMAND_NAMES.get(controlword, hex(controlword))}' "
                         f"refused: expected {expect}, drive is in {state_name(sw)} (statusword 0x{sw:04X})")

    def enable(self, reset_fault: bool) -> None:
        """Walk the power state machine to OPERATION ENABLED (2, 3, 4; fault reset 15 only if allowed)."""
        sw = self.statusword()
        state = state_name(sw)
        if state in ("FAULT", "FAULT REACTION ACTIVE"):
            if not reset_fault:
                raise DriveError(f"drive {self.node_id}: in {state} (0x603F = "
                                 f"0x{int(self.node.sdo[0x603F].raw):04X}); fault reset not allowed")
            self.node.sdo[0x6040].raw = 0x00  # bit 7 low, so the reset below is a rising edge
            self.command(FAULT_RESET, "SWITCH ON DISABLED")
        elif state not in ("SWITCH ON DISABLED", "READY TO SWITCH ON", "SWITCHED ON"):
            self.command(0x00, "SWITCH ON DISABLED")  # disable voltage from QUICK STOP/ENABLED
        self.command(SHUTDOWN, "READY TO SWITCH ON")
        self.command(SWITCH_ON, "SWITCHED ON")
        self.command(ENABLE_OPERATION, "OPERATION ENABLED")

    # --- the control cycle ----------------------------------------------------------------------------
    def send_setpoint(self, controlword: int, velocity: int) -> None:
        """RPDO1; the drive applies it at the next SYNC."""
        rpdo = self.node.rpdo[1]
        rpdo["Controlword"].raw = controlword
        rpdo["Target velocity"].raw = max(-2**31, min(2**31 - 1, velocity))
        rpdo.transmit()
