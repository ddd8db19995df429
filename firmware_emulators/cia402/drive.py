"""One CiA 402 wheel drive on CAN: NMT, SDO, PDOs, SYNC, EMCY, the power state machine and the motor.

Stepped by the harness: `step(t, rx)` takes the frames the bus delivered and returns those the node
sends; the motor runs in fixed 1 ms ticks between them. Units: velocities in encoder increments/s,
accelerations in increments/s^2, torque/current in thousandths of the rated value (see the EDS).
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import cast

from core.protocols import canopen as co
from firmware_emulators.can_device import CanFrame
from firmware_emulators.cia402.motor import TICK, MotorModel, MotorParams
from firmware_emulators.cia402.nmt import NmtSlave
from firmware_emulators.cia402.od import EDS_PATH, AccessError, ObjectStore
from firmware_emulators.cia402.pdo import Pdo
from firmware_emulators.cia402.power import PowerStateMachine, State
from firmware_emulators.cia402.sdo import SdoServer

PV, CSV = 3, 9
FOLLOWING_ERROR = 0x8611  # EMCY / 0x603F codes (CiA 402): position/velocity following error
OVER_CURRENT = 0x2310  # continuous over-current
SYNC_LOST = 0x8100  # EMCY (CiA 301): communication, generic: the master's SYNC stopped
# Decision (the maker's: CiA 301 leaves the SYNC consumer's timeout open): the SYNC is lost after five
# communication cycle periods (0x1006) without one, longer than a core waits for a late stream (0.06 s)
SYNC_LOST_PERIODS = 5
STOPPED_BELOW = 0.5  # motor rad/s under which a stop ramp counts as finished
# Decision (CiA 402 leaves it to the maker): a fault reaction that has not stopped the motor in this
# long (a load overpowering it) ends by switching the power stage off.
FAULT_REACTION_TIMEOUT = 1.0
# The objects the velocity loop reads and publishes every tick
HEARTBEAT, MODE, MODE_DISPLAY = (0x1017, 0), (0x6060, 0), (0x6061, 0)
STATUSWORD, POSITION_ACTUAL, VELOCITY_ACTUAL = (0x6041, 0), (0x6064, 0), (0x606C, 0)
MAX_TORQUE, MAX_CURRENT, TORQUE_ACTUAL, CURRENT_ACTUAL = (0x6072, 0), (0x6073, 0), (0x6077, 0), (0x6078, 0)
MAX_SPEED, TARGET_VELOCITY = (0x6080, 0), (0x60FF, 0)


@dataclass(frozen=True)
class WheelTruth:
    """What the drive gives the world: wheel speed (rad/s), the torque it applies (N m), angle (rad)."""

    speed: float
    torque: float
    angle: float
    brake: float = 0.0  # N m at the wheel the holding brake can hold (0: released)


class Cia402Drive:
    def __init__(self, node_id: int, params: MotorParams | None = None, *, eds: str | Path = EDS_PATH,
                 boot_delay: float = 0.05) -> None:
        if not 1 <= node_id <= 127:
            raise ValueError(f"node id {node_id} is not 1..127")
        self.node_id = node_id
        self.params = params or MotorParams()
        self.motor = MotorModel(self.params)
        self.store = ObjectStore(node_id, eds)
        # The velocity loop runs 1000 times per drive and simulated second: it reads and writes its
        # (integer) objects in the store's dict directly, not through the checked accessors.
        self._ints = cast(dict[tuple[int, int], int], self.store.values)
        self.nmt = NmtSlave(boot_delay)
        self.sdo = SdoServer(self.store)
        self.rpdos = [Pdo(self.store, 0x1400 + n, 0x1600 + n) for n in range(4)]
        self.tpdos = [Pdo(self.store, 0x1800 + n, 0x1A00 + n) for n in range(4)]
        self.power = PowerStateMachine()
        self._tick_t = 0.0
        self._out: list[CanFrame] = []
        self._following_for = 0.0
        self._limited_for = 0.0
        self._reacting_for = 0.0
        self._last_sync: float | None = None  # the SYNC watchdog is armed by a SYNC in Operation Enabled
        self._install_hooks()
        self._apply_params()
        self.power.initialised()

    def _apply_params(self) -> None:
        """The motor's figures in the objects that describe it (the EDS holds the default motor's)."""
        st, p = self.store, self.params
        st[(0x6076, 0)] = round(p.rated_torque * 1000)  # mN m
        st[(0x6075, 0)] = round(p.rated_current * 1000)  # mA
        st[(0x6080, 0)] = round(p.max_speed_rpm)
        st[(0x608F, 1)] = p.encoder_counts
        st[(0x6091, 1)] = round(p.gear_ratio)

    def _install_hooks(self) -> None:
        st = self.store
        st.on_write[(0x6040, 0)] = lambda cw: self._controlword(int(cw))
        st.on_write[(0x6060, 0)] = lambda _: self._publish()  # 0x6061 follows at once
        st.on_write[(0x605A, 0)] = lambda v: setattr(self.power, "quick_stop_option", v)
        st.on_write[(0x1017, 0)] = lambda v: self.nmt.heartbeat_period_changed(
            self._tick_t, int(v))
        supported = st[(0x6502, 0)]
        st.validators[(0x6060, 0)] = lambda m: (
            None if isinstance(m, int) and 1 <= m <= 32 and supported >> (m - 1) & 1
            else co.SdoAbort.VALUE_RANGE)

    # --- the harness interface ------------------------------------------------------------------------
    def set_truth(self, load_torque: float) -> None:
        """Torque the world applies to the wheel (N m)."""
        self.motor.load_torque = load_torque

    def truth(self) -> WheelTruth:
        return WheelTruth(self.motor.wheel_speed, self.motor.wheel_torque,
                          self.motor.angle / self.params.gear_ratio,
                          self.params.brake_torque * self.params.gear_ratio if self.brake_engaged else 0.0)

    @property
    def brake_engaged(self) -> bool:
        """Decision (the maker's, as on servo amplifiers with a brake output): the motor's holding brake
        holds whenever the power stage does not, i.e. outside Operation Enabled and the two stopping
        states, which brake with the motor first."""
        return self.power.state not in (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE,
                                        State.FAULT_REACTION_ACTIVE)

    def next_event(self) -> float:
        return self._tick_t + TICK  # the velocity loop never rests

    def step(self, t: float, rx: list[CanFrame]) -> list[CanFrame]:
        for frame in sorted(rx, key=lambda f: f.t):
            self._advance_watching(frame.t)
            self._receive(max(frame.t, self._tick_t), frame)
        self._advance_watching(t)
        out, self._out = self._out, []
        return out

    def _advance_watching(self, to: float) -> None:
        """Advance to `to`, the SYNC watchdog tripping on its own tick on the way."""
        due = self._sync_deadline()
        if due is not None and due < to:
            self._advance(due)
            self._sync_lost()
        self._advance(to)

    def _sync_deadline(self) -> float | None:
        period_us = self._ints.get((0x1006, 0), 0)
        if self.power.state is not State.OPERATION_ENABLED or not period_us:
            self._last_sync = None  # armed again by the next SYNC in Operation Enabled
        if self._last_sync is None:
            return None
        return self._last_sync + SYNC_LOST_PERIODS * period_us * 1e-6

    def _sync_lost(self) -> None:
        """No SYNC for SYNC_LOST_PERIODS x 0x1006 in Operation Enabled: the master is gone (it crashed, the
        bus or this drive's controller is off); the drive reacts as 0x6007 says, by itself: 1 its fault
        (EMCY 0x8100, latched), 2 disable voltage, 3 quick stop, 0 nothing."""
        self._last_sync = None
        option = self._ints.get((0x6007, 0), 1)
        if option == 1:
            self._fault(SYNC_LOST)
        elif option in (2, 3):
            self._controlword(0x0000 if option == 2 else 0x0002)  # disable voltage / quick stop

    def inject_fault(self, code: int) -> None:
        """A fault the model does not produce itself (e.g. a harness fault scenario)."""
        self._fault(code)

    # --- frames ---------------------------------------------------------------------------------------
    def _send(self, t: float, frame: tuple[int, bytes]) -> None:
        self._out.append(CanFrame(t, frame[0], frame[1]))

    def _receive(self, t: float, f: CanFrame) -> None:
        state = self.nmt.state
        if state is None:
            return  # booting: the controller is not on the bus yet
        if f.can_id == co.NMT_ID:
            decoded = co.decode_nmt(f.data)
            if decoded is not None and decoded[1] in (0, self.node_id):
                self._nmt(t, decoded[0])
            return
        if state is co.NmtState.STOPPED:
            return
        if f.can_id == co.SDO_RX_BASE + self.node_id:
            reply = self.sdo.handle(t, f.data)
            if reply is not None:
                self._send(t, (co.SDO_TX_BASE + self.node_id, reply))
        elif f.can_id == self.store[(0x1005, 0)] & 0x7FF:
            self._sync(t)
        elif state is co.NmtState.OPERATIONAL:
            for pdo in self.rpdos:
                if pdo.valid and f.can_id == pdo.cob_id:
                    if pdo.trans_type <= 240:
                        pdo.pending = f.data
                    else:
                        self._apply_rpdo(pdo, f.data)

    def _apply_rpdo(self, pdo: Pdo, data: bytes) -> None:
        with contextlib.suppress(AccessError):  # an out-of-range value is not applied (as by SDO)
            pdo.unpack(data)

    def _sync(self, t: float) -> None:
        if self.nmt.state is not co.NmtState.OPERATIONAL:
            return
        if self.power.state is State.OPERATION_ENABLED:
            self._last_sync = t
        for pdo in self.rpdos:
            if pdo.pending is not None and pdo.valid:
                self._apply_rpdo(pdo, pdo.pending)
            pdo.pending = None
        self._publish()
        for pdo in self.tpdos:
            if pdo.valid and pdo.on_sync():
                data = pdo.pack()
                pdo.sent(t, data)
                self._send(t, (pdo.cob_id, data))

    def _nmt(self, t: float, cmd: co.NmtCommand) -> None:
        reset = self.nmt.command(t, cmd)
        if reset == "node":
            self.store.reset(0x0000, 0xFFFF)
            self._apply_params()
            self.power = PowerStateMachine()
            self.power.initialised()
        elif reset == "communication":
            self.store.reset(0x1000, 0x1FFF)
        if reset:
            for pdo in (*self.rpdos, *self.tpdos):
                pdo.pending, pdo.last_sent, pdo.sync_count = None, None, 0

    # --- CiA 402 --------------------------------------------------------------------------------------
    def _controlword(self, cw: int) -> None:
        was = self.power.state
        self.power.controlword(cw)
        if was is State.FAULT and self.power.state is State.SWITCH_ON_DISABLED:
            self.store[(0x603F, 0)] = 0
            self.store[(0x1001, 0)] = 0
            self._following_for = self._limited_for = 0.0
            self._send(self._tick_t, co.emcy(self.node_id, 0x0000, 0))  # error reset
        if self.power.state is not was:
            self.motor.demand = self.motor.omega  # ramps start from the present speed
        self._publish()

    def _fault(self, code: int) -> None:
        if self.power.state in (State.FAULT, State.FAULT_REACTION_ACTIVE):
            return
        register = 0x01 | (0x02 if code >> 12 == 2 else 0x20)  # generic + current / profile-specific
        self.store[(0x603F, 0)] = code
        self.store[(0x1001, 0)] = register
        self.power.fault()
        self.motor.demand = self.motor.omega  # the fault reaction's ramp starts from the present speed
        if self.nmt.state in (co.NmtState.PRE_OPERATIONAL, co.NmtState.OPERATIONAL):
            self._send(self._tick_t, co.emcy(self.node_id, code, register))

    def _ramp(self, target: float, accel: float) -> float:
        d = self.motor.demand
        step = accel * TICK
        return min(target, d + step) if target > d else max(target, d - step)

    def _tick(self) -> None:
        st, p, m = self._ints, self.params, self.motor
        cpr = p.counts_per_rad
        max_speed = st[MAX_SPEED] * 2 * math.pi / 60
        target = max(-max_speed, min(max_speed, st[TARGET_VELOCITY] / cpr))
        mode = st[MODE]
        power = self.power
        s = power.state
        if s is State.OPERATION_ENABLED:
            if mode == CSV:
                demand = target
            elif mode == PV:
                accel = st[(0x6083, 0)] if abs(target) > abs(m.demand) else st[(0x6084, 0)]
                demand = self._ramp(target, accel / cpr)
            else:
                demand = m.demand
        elif s is State.QUICK_STOP_ACTIVE or s is State.FAULT_REACTION_ACTIVE:
            option = st[(0x605A, 0)] if s is State.QUICK_STOP_ACTIVE else st[(0x605E, 0)]
            ramp = {1: 0x6084, 5: 0x6084, 2: 0x6085, 6: 0x6085}.get(option)
            decel = None if ramp is None else st[(ramp, 0)]  # others: at the torque limit
            if s is State.FAULT_REACTION_ACTIVE and option == 0:
                power.update(stopped=True)  # disable drive function: no ramp
            demand = 0.0 if decel is None else self._ramp(0.0, decel / cpr)
        else:
            demand = 0.0
        limit = min(st[MAX_TORQUE], st[MAX_CURRENT]) / 1000.0 * p.rated_torque
        m.step(power.power_on, demand, min(limit, p.peak_torque))
        now = power.state
        if now is State.QUICK_STOP_ACTIVE or now is State.FAULT_REACTION_ACTIVE:
            self._reacting_for = self._reacting_for + TICK if s is State.FAULT_REACTION_ACTIVE else 0.0
            power.update(stopped=(demand == 0.0 and abs(m.omega) < STOPPED_BELOW)
                         or self._reacting_for > FAULT_REACTION_TIMEOUT)
        self._check_faults(target)

    def _steady_ticks(self, to: float, nmt_due: float | None) -> int:
        """The ticks up to `to` (and before the NMT's next event) in which only the velocity loop runs at a
        constant demand: enabled in CSV (or a mode with no ramp), or not enabled at all. `_tick`'s and
        the motor's arithmetic, operation for operation, on locals: the same doubles at a third of the
        cost. Stops after a tick that faults. How many ticks it ran (0: the next one is not steady)."""
        st, p, m, power = self._ints, self.params, self.motor, self.power
        s = power.state
        enabled_op = s is State.OPERATION_ENABLED
        mode = st[MODE]
        if (enabled_op and mode == PV) or s is State.QUICK_STOP_ACTIVE or s is State.FAULT_REACTION_ACTIVE:
            return 0
        cpr = p.counts_per_rad
        max_speed = st[MAX_SPEED] * 2 * math.pi / 60
        target = max(-max_speed, min(max_speed, st[TARGET_VELOCITY] / cpr))
        demand = (target if mode == CSV else m.demand) if enabled_op else 0.0
        limit = min(st[MAX_TORQUE], st[MAX_CURRENT]) / 1000.0 * p.rated_torque
        lim = min(limit, p.peak_torque)
        enabled = power.power_on
        kp, ki, load, viscous, inertia = m._kp, m._ki, m.load_torque / p.gear_ratio, p.viscous, m.p.inertia
        omega, angle, integral, torque, limited = m.omega, m.angle, m._integral, m.torque, m.limited
        window = st[(0x2001, 0)] / p.counts_per_rad
        limited_max, following_max = st[(0x2003, 0)], st[(0x2002, 0)]
        following_for, limited_for = self._following_for, self._limited_for
        tick_t, end = self._tick_t, to + 1e-12
        due = math.inf if nmt_due is None else nmt_due
        fault = 0
        n = 0
        while tick_t + TICK <= end and tick_t + TICK < due:
            tick_t += TICK
            n += 1
            if enabled:
                err = demand - omega
                unclamped = kp * err + integral + ki * err * TICK
                torque = max(-lim, min(lim, unclamped))
                limited = torque != unclamped
                if not limited:
                    integral += ki * err * TICK
            else:
                torque, limited, integral = 0.0, False, 0.0
            accel = (torque + load - viscous * omega) / inertia
            omega += accel * TICK
            angle += omega * TICK
            if enabled_op:
                following_for = following_for + TICK if abs(demand - omega) > window else 0.0
                limited_for = limited_for + TICK if limited else 0.0
                if limited_for * 1000 > limited_max:
                    fault = OVER_CURRENT
                elif following_for * 1000 > following_max:
                    fault = FOLLOWING_ERROR
                if fault:
                    break
            else:
                following_for = limited_for = 0.0
        if n:
            m.demand, m.omega, m.angle, m._integral, m.torque, m.limited = (demand, omega, angle, integral,
                                                                            torque, limited)
            self._following_for, self._limited_for, self._tick_t = following_for, limited_for, tick_t
            if fault:
                self._fault(fault)
        return n

    def _check_faults(self, target: float) -> None:
        st, m = self._ints, self.motor
        if self.power.state is not State.OPERATION_ENABLED:
            self._following_for = self._limited_for = 0.0
            return
        window = st[(0x2001, 0)] / self.params.counts_per_rad
        self._following_for = self._following_for + TICK if abs(m.demand - m.omega) > window else 0.0
        self._limited_for = self._limited_for + TICK if m.limited else 0.0
        if self._limited_for * 1000 > st[(0x2003, 0)]:
            self._fault(OVER_CURRENT)
        elif self._following_for * 1000 > st[(0x2002, 0)]:
            self._fault(FOLLOWING_ERROR)

    def _publish(self) -> None:
        """The live objects, as the master reads them by SDO or PDO."""
        st, m, p = self._ints, self.motor, self.params
        s = self.power.state
        sw = self.power.statusword() | 0x0200  # remote: controlled over the bus
        velocity = round(m.omega * p.counts_per_rad)
        mode = st[MODE]
        if s is State.OPERATION_ENABLED:
            if mode == PV:
                if abs(velocity - st[TARGET_VELOCITY]) <= st[(0x2001, 0)]:
                    sw |= 0x0400  # target reached
                if abs(m.omega) < STOPPED_BELOW:
                    sw |= 0x1000  # speed = 0
            elif mode == CSV:
                sw |= 0x1000  # drive follows the command value
                if self._following_for > 0:
                    sw |= 0x2000  # following error
        elif s is State.QUICK_STOP_ACTIVE and abs(m.omega) < STOPPED_BELOW:
            sw |= 0x0400
        if m.limited:
            sw |= 0x0800  # internal limit active
        st[STATUSWORD] = sw
        st[MODE_DISPLAY] = mode
        st[VELOCITY_ACTUAL] = max(-2**31, min(2**31 - 1, velocity))
        st[POSITION_ACTUAL] = (round(m.angle * p.counts_per_rad) + 2**31) % 2**32 - 2**31
        st[TORQUE_ACTUAL] = max(-32768, min(32767, round(m.torque / p.rated_torque * 1000)))
        st[CURRENT_ACTUAL] = max(-32768, min(32767, round(m.current / p.rated_current * 1000)))

    def _advance(self, to: float) -> None:
        # Between two received frames nothing writes the communication objects, so the heartbeat period
        # and the event-driven TPDOs are read once per call, not once per tick. The live objects are
        # published when something can read them: an event-driven TPDO each tick, else once at the end
        # (before the frame that follows, a SYNC or an SDO, is handled).
        heartbeat_ms = self._ints[HEARTBEAT]
        event_tpdos = [pdo for pdo in self.tpdos if pdo.event_driven and pdo.valid]
        nmt = self.nmt
        ticked = False
        while self._tick_t + TICK <= to + 1e-12:
            if not event_tpdos and not self.sdo.busy and self._steady_ticks(to, nmt.next_event()):
                ticked = True
                continue
            self._tick_t += TICK
            t = self._tick_t
            self._tick()
            ticked = True
            if event_tpdos or self.sdo.busy:
                self._publish()
            due = nmt.next_event()
            if due is not None and t >= due:
                for state in nmt.poll(t, heartbeat_ms):
                    self._send(t, co.heartbeat(self.node_id, state))
            if self.sdo.busy:
                poll = self.sdo.poll(t)
                if poll is not None:
                    self._send(t, (co.SDO_TX_BASE + self.node_id, poll))
            if nmt.state is co.NmtState.OPERATIONAL:
                for pdo in event_tpdos:
                    if pdo.on_tick(t):
                        data = pdo.pack()
                        pdo.sent(t, data)
                        self._send(t, (pdo.cob_id, data))
        if ticked:
            self._publish()
