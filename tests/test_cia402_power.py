"""The CiA 402 power state machine against the standard's transition table, as a stateful property test."""

from __future__ import annotations

from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule

from firmware_emulators.cia402.power import PowerStateMachine, State, state_from_statusword

NR, SOD, RTSO, SO, OE, QSA, FRA, F = (
    "NOT READY TO SWITCH ON", "SWITCH ON DISABLED", "READY TO SWITCH ON", "SWITCHED ON",
    "OPERATION ENABLED", "QUICK STOP ACTIVE", "FAULT REACTION ACTIVE", "FAULT")


def command(cw: int) -> str | None:
    """CiA 402 table 'device control commands': bits 7, 3, 2, 1, 0 (x = don't care)."""
    b7, b3, b2, b1, b0 = (cw >> 7) & 1, (cw >> 3) & 1, (cw >> 2) & 1, (cw >> 1) & 1, cw & 1
    if b7:
        return None  # fault reset (on its rising edge) - no device control command
    if (b2, b1, b0) == (1, 1, 0):
        return "shutdown"
    if (b3, b2, b1, b0) == (0, 1, 1, 1):
        return "switch on"
    if (b3, b2, b1, b0) == (1, 1, 1, 1):
        return "enable operation"
    if b1 == 0:
        return "disable voltage"
    if (b2, b1) == (0, 1):
        return "quick stop"
    raise AssertionError(f"unreachable {cw:#x}")


# (state, command) -> next state, CiA 402 transitions 2-12 and 16 (3+4 for 'enable' from RTSO)
TABLE = {
    (SOD, "shutdown"): RTSO,
    (RTSO, "switch on"): SO, (RTSO, "enable operation"): OE,
    (RTSO, "disable voltage"): SOD, (RTSO, "quick stop"): SOD,
    (SO, "enable operation"): OE, (SO, "shutdown"): RTSO,
    (SO, "disable voltage"): SOD, (SO, "quick stop"): SOD,
    (OE, "switch on"): SO, (OE, "shutdown"): RTSO, (OE, "disable voltage"): SOD, (OE, "quick stop"): QSA,
    (QSA, "disable voltage"): SOD,
}


class PowerMachine(RuleBasedStateMachine):
    @initialize(option=st.integers(0, 8))
    def power_on(self, option: int) -> None:
        self.sm = PowerStateMachine()
        self.sm.quick_stop_option = option
        self.option = option
        assert self.sm.state is State.NOT_READY_TO_SWITCH_ON
        self.sm.initialised()  # transition 1
        self.model = SOD
        self.last_cw = 0

    @rule(cw=st.one_of(st.sampled_from([0x00, 0x02, 0x06, 0x07, 0x0F, 0x80, 0x86, 0x8F]),
                       st.integers(0, 0xFFFF)))
    def controlword(self, cw: int) -> None:
        rising = bool(cw & 0x80) and not self.last_cw & 0x80
        self.last_cw = cw
        self.sm.controlword(cw)
        if self.model == F:
            if rising:
                self.model = SOD  # 15
            return
        if self.model == FRA:
            return
        cmd = command(cw)
        nxt = TABLE.get((self.model, cmd)) if cmd else None
        if self.model == OE and cmd == "quick stop" and self.option == 0:
            nxt = SOD  # 11 then 12 at once: option 0 disables the drive function
        if self.model == QSA and cmd == "enable operation" and self.option >= 5:
            nxt = OE  # 16: allowed only for the options that stay in QUICK STOP ACTIVE
        if nxt is not None:
            self.model = nxt

    @rule()
    def fault(self) -> None:
        self.sm.fault()
        if self.model not in (F, FRA):
            self.model = FRA  # 13

    @rule()
    def motion_stopped(self) -> None:
        self.sm.update(stopped=True)
        if self.model == FRA:
            self.model = F  # 14
        elif self.model == QSA and 1 <= self.option <= 4:
            self.model = SOD  # 12, automatic after the ramp

    @rule()
    def still_moving(self) -> None:
        self.sm.update(stopped=False)  # nothing automatic happens while the motor turns

    @invariant()
    def statusword_matches_the_table(self) -> None:
        sw = self.sm.statusword()
        assert state_from_statusword(sw) is State(self.model)
        assert self.sm.state.value == self.model
        if self.model in (RTSO, SO, OE):
            assert sw & 0x20  # quick stop bit: 1 = not quick-stopping
        if self.model == QSA:
            assert not sw & 0x20
        assert self.sm.power_on == (self.model in (OE, QSA, FRA))


TestPowerStateMachine = PowerMachine.TestCase
TestPowerStateMachine.settings = settings(max_examples=150, stateful_step_count=40, deadline=None)
