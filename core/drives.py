"""The two wheel drives of the differential base: v/ω -> wheel velocities -> CSV set-points + SYNC.

The control cycle is the core's: `cycle(t, v, omega)` sends both RPDOs and one SYNC, with `t` the
core's time (from its sensors' timestamps), which also times the heartbeat consumer. Faults latch a
quick stop of both drives until `recover()`:
- a drive silent for longer than `heartbeat_timeout` (core time) -> quick stop both, report;
- an EMCY from either drive -> quick stop both, report the code; the drive itself is in FAULT;
- no TPDO feedback from a drive for more than `feedback_cycles` cycles (frames lost or corrupted) ->
  the same;
- each cycle first waits up to `feedback_wait` (wall clock) for both drives' answers to the previous
  SYNC (`await_feedback`): on CAN they come within a millisecond, so the cycle reads the feedback of
  SYNC k-1 whatever the CAN thread's scheduling (a lockstep rig, which decides when they come, writes a
  longer bound); a drive that does not answer costs each cycle the bound until its watchdog trips;
- decision: no automatic fault reset. `recover()` (the operator's or controller's decision) resets
  faults (CiA 402 transition 15) and walks both drives back to OPERATION ENABLED.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import canopen

from core.config import Section
from core.description import RobotDescription
from core.drivers.cia402 import ENABLE_OPERATION, QUICK_STOP, SDO_TIMEOUT, Cia402Client, DriveError, Feedback

EMCY_NAMES = {0x2310: "continuous over-current", 0x8611: "following error", 0x0000: "error reset"}


@dataclass(frozen=True)
class WheelGeometry:
    wheel_radius: float  # m
    track_width: float  # m, between the wheels' contact points
    gear_ratio: float  # motor revolutions per wheel revolution
    encoder_counts: int  # increments per motor revolution

    @classmethod
    def from_description(cls, d: RobotDescription) -> WheelGeometry:
        return cls(d.base.wheel_radius, d.base.track_width, d.base.gear_ratio, d.motor.encoder_counts)

    def wheel_speeds(self, v: float, omega: float) -> tuple[float, float]:
        """(left, right) wheel angular velocities (rad/s) for forward speed v (m/s) and yaw rate ω (rad/s)."""
        half = self.track_width / 2.0
        return (v - omega * half) / self.wheel_radius, (v + omega * half) / self.wheel_radius

    def yaw_rate(self, left: float, right: float) -> float:
        """The base's yaw rate (rad/s) from the wheel angular velocities (rad/s, forward positive)."""
        return (right - left) * self.wheel_radius / self.track_width

    def counts_per_s(self, wheel_rad_s: float) -> int:
        """Motor velocity in encoder increments/s (the drives' velocity unit) for a wheel velocity."""
        return round(wheel_rad_s * self.gear_ratio * self.encoder_counts / (2.0 * math.pi))

    def wheel_rad_s(self, counts_per_s: int) -> float:
        return counts_per_s * 2.0 * math.pi / (self.gear_ratio * self.encoder_counts)


@dataclass(frozen=True)
class DriveStatus:
    ok: bool  # both drives enabled and following set-points
    fault: str | None  # why the base is stopped (latched until recover())
    left: Feedback
    right: Feedback
    left_speed: float  # wheel rad/s, forward positive
    right_speed: float


class DifferentialDrives:
    def __init__(self, network: canopen.Network, eds: str | Path, geometry: WheelGeometry, *,
                 left_node: int = 1, right_node: int = 2, left_sign: int = 1, right_sign: int = -1,
                 heartbeat_ms: int = 50, heartbeat_timeout: float = 0.2, feedback_cycles: int = 5,
                 feedback_wait: float = 0.005,
                 sdo_timeout: float = SDO_TIMEOUT, cycle: float = 0.02) -> None:
        """`*_sign`: +1 if the drive's positive direction drives its wheel forward. Decision: the right
        motor is mounted mirrored (-1), as on most differential bases."""
        self.network = network
        self.geometry = geometry
        self.left = Cia402Client(network, left_node, str(eds), sdo_timeout=sdo_timeout)
        self.right = Cia402Client(network, right_node, str(eds), sdo_timeout=sdo_timeout)
        self.signs = (left_sign, right_sign)
        self.heartbeat_ms = heartbeat_ms
        self.sync_period = cycle  # s between SYNCs: the drives' own watchdog on them (0x1006)
        self.heartbeat_timeout = heartbeat_timeout
        self.feedback_cycles = feedback_cycles
        self.feedback_wait = feedback_wait
        self._answered: tuple[int, int] | None = None  # each drive's TPDO2 count when the last SYNC went
        self.fault: str | None = None
        self._seen: dict[int, tuple[int, float]] = {}  # node -> (heartbeat count, core time it changed)
        self._fed: dict[int, tuple[int, int]] = {}  # node -> (TPDO1 count, cycles since it changed)

    @classmethod
    def from_config(cls, sec: Section, description: RobotDescription) -> DifferentialDrives:
        """[drives] table: `can` (python-can options: interface, channel, ...), `eds`, node IDs, signs,
        heartbeat, the SDO reply timeout. The bus is whatever python-can opens from those options."""
        options = bus_options(sec.table("can"))
        sign = {"forward": 1, "reverse": -1}
        directions = ("forward", "reverse")
        settings: dict[str, Any] = dict(
            left_node=sec.integer("left_node", 1, min=1, max=127),
            right_node=sec.integer("right_node", 2, min=1, max=127),
            left_sign=sign[sec.text("left_direction", "forward", choices=directions)],
            right_sign=sign[sec.text("right_direction", "reverse", choices=directions)],
            # the watchdogs: a drive silent for up to 1 s (1 m at 1 m/s) is the most a base may run on
            heartbeat_ms=sec.integer("heartbeat_ms", 50, min=1, max=500),
            heartbeat_timeout=sec.number("heartbeat_timeout", 0.2, min=0.002, max=1.0),
            feedback_cycles=sec.integer("feedback_cycles", 5, min=1, max=50),  # 1 s at 50 Hz
            # s of wall clock: a lockstep rig's CAN thread may be starved; beyond 2 s the rig gives up
            feedback_wait=sec.number("feedback_wait", 0.005, min=0.0, max=2.0),
            # s: a lockstep rig's starved emulator may answer late; beyond a minute nothing will answer
            sdo_timeout=sec.number("sdo_timeout", SDO_TIMEOUT, min=0.001, max=60.0))
        if settings["heartbeat_timeout"] <= settings["heartbeat_ms"] / 1000.0:
            raise sec.error("heartbeat_timeout", f"must be longer than the heartbeat period, "
                                                 f"heartbeat_ms = {settings['heartbeat_ms']}")
        eds = sec.text("eds")
        sec.finish()  # every key checked before the bus is opened
        try:
            bus = can.Bus(**options)
        except (can.CanError, ValueError, OSError, TypeError) as exc:
            raise sec.error("can", f"cannot open the CAN bus {options!r}: {exc}") from None
        network = canopen.Network(bus)
        network.connect()
        return cls(network, eds, WheelGeometry.from_description(description),
                   cycle=1.0 / description.control.rate_hz, **settings)

    @property
    def clients(self) -> tuple[Cia402Client, Cia402Client]:
        return self.left, self.right

    def start(self, t: float) -> None:
        """Boot-up (after a reset), PDO configuration by SDO, NMT start, both to OPERATION ENABLED."""
        for c in self.clients:
            c.reset_and_wait_bootup()
            c.configure(self.heartbeat_ms, round(self.sync_period * 1e6))
        for c in self.clients:
            c.start()
            c.enable(reset_fault=False)
        self._arm(t)

    def skipped_to(self, t: float) -> None:
        """The core skipped cycles (behind, or a lost stream): the heartbeat and feedback checks count
        from core time t on, since a jump in core time is no silence of a drive. A fault stays."""
        self._seen = {n: (count, t) for n, (count, _) in self._seen.items()}
        self._fed = {n: (stamp, 0) for n, (stamp, _) in self._fed.items()}

    def _arm(self, t: float) -> None:
        self.fault = None
        self._seen = {c.node_id: (c.heartbeats, t) for c in self.clients}
        self._fed = {c.node_id: (c.feedback.stamp, 0) for c in self.clients}
        for c in self.clients:
            c.take_emcy()

    def recover(self, t: float) -> None:
        """Reset faults and enable both drives again (raises DriveError naming a drive that refuses)."""
        for c in self.clients:
            c.send_setpoint(0x00, 0)  # the RPDO must not fight the SDO walk (applied at SYNC)
        self.network.sync.transmit()
        for c in self.clients:
            c.enable(reset_fault=True)
        self._arm(t)

    def _check(self, t: float) -> None:
        if self.fault is not None:
            return
        for c in self.clients:
            count, since = self._seen[c.node_id]
            now_count = c.heartbeats
            if now_count != count:
                self._seen[c.node_id] = (now_count, t)
            elif t - since > self.heartbeat_timeout:
                self.fault = f"drive {c.node_id}: no heartbeat for {t - since:.3f} s"
                return
            stamp, missed = self._fed[c.node_id]
            missed = 0 if c.feedback.stamp != stamp else missed + 1
            self._fed[c.node_id] = (c.feedback.stamp, missed)
            if missed > self.feedback_cycles:
                self.fault = f"drive {c.node_id}: no TPDO feedback for {missed} cycles"
                return
            for code, register in c.take_emcy():
                if code != 0x0000:
                    self.fault = (f"drive {c.node_id}: EMCY 0x{code:04X} "
                                  f"({EMCY_NAMES.get(code, 'unknown')}), error register 0x{register:02X}")
                    return

    def await_feedback(self) -> None:
        """Before a cycle reads the feedback: wait up to `feedback_wait` for both drives' TPDO2 answering
        the previous cycle's SYNC (none while stopped by a fault, or before the first SYNC)."""
        if self._answered is None or self.fault is not None:
            return
        # wall clock only as a port timeout would: it bounds how long the cycle waits for the bus; what the
        # cycle decides comes from the TPDO's own SYNC stamp, never from this clock
        deadline = time.monotonic() + self.feedback_wait
        for c, seen in zip(self.clients, self._answered, strict=True):
            if not c.wait_positions(seen, max(deadline - time.monotonic(), 0.0)):
                break  # late or lost: the feedback watchdog counts it
        self._answered = None

    def cycle(self, t: float, v: float, omega: float) -> DriveStatus:
        """One control cycle at core time t: set-points for (v, ω) (or quick stop), then SYNC."""
        self._check(t)
        left_w, right_w = self.geometry.wheel_speeds(v, omega)
        if self.fault is None:
            for c, w, s in zip(self.clients, (left_w, right_w), self.signs, strict=True):
                c.send_setpoint(ENABLE_OPERATION, s * self.geometry.counts_per_s(w))
            self._answered = (self.left.feedback.positions, self.right.feedback.positions)
            self.network.sync.transmit()
        else:
            self.stop()
        return self.status()

    def status(self) -> DriveStatus:
        fl, fr = self.left.feedback, self.right.feedback
        ok = self.fault is None and fl.state == fr.state == "OPERATION ENABLED"
        g = self.geometry
        return DriveStatus(ok, self.fault, fl, fr, self.signs[0] * g.wheel_rad_s(fl.velocity),
                           self.signs[1] * g.wheel_rad_s(fr.velocity))

    def stop(self) -> None:
        """Quick stop both (they then go to SWITCH ON DISABLED, 0x605A = 2)."""
        for c in self.clients:
            c.send_setpoint(QUICK_STOP, 0)
        self.network.sync.transmit()

    def close(self) -> None:
        self.network.disconnect()


def bus_options(sec: Section) -> dict[str, Any]:
    """python-can options from a [can] table, as given (interface, channel, bitrate, ...)."""
    return {k: sec.raw(k) for k in list(sec.keys())}


__all__ = ["DifferentialDrives", "DriveError", "DriveStatus", "WheelGeometry", "bus_options"]
