"""The CiA 402 power state machine (controlword 0x6040 -> state -> statusword 0x6041), as a pure object.

Transitions are numbered as in CiA 402. The drive tells it when a fault occurs (`fault`) and when a
stop ramp has ended (`update(stopped=True)`); it never reads a clock.
"""

from __future__ import annotations

import enum


class State(enum.Enum):
    NOT_READY_TO_SWITCH_ON = "NOT READY TO SWITCH ON"
    SWITCH_ON_DISABLED = "SWITCH ON DISABLED"
    READY_TO_SWITCH_ON = "READY TO SWITCH ON"
    SWITCHED_ON = "SWITCHED ON"
    OPERATION_ENABLED = "OPERATION ENABLED"
    QUICK_STOP_ACTIVE = "QUICK STOP ACTIVE"
    FAULT_REACTION_ACTIVE = "FAULT REACTION ACTIVE"
    FAULT = "FAULT"


# statusword bits 0-3, 5, 6 of each state (CiA 402 table); bit 4 (voltage enabled) is added when on
STATUS_BITS = {
    State.NOT_READY_TO_SWITCH_ON: 0x00,
    State.SWITCH_ON_DISABLED: 0x40,
    State.READY_TO_SWITCH_ON: 0x21,
    State.SWITCHED_ON: 0x23,
    State.OPERATION_ENABLED: 0x27,
    State.QUICK_STOP_ACTIVE: 0x07,
    State.FAULT_REACTION_ACTIVE: 0x0F,
    State.FAULT: 0x08,
}


class Command(enum.Enum):
    SHUTDOWN = "shutdown"
    SWITCH_ON = "switch on"  # also "disable operation"
    ENABLE_OPERATION = "enable operation"  # also "switch on + enable operation"
    DISABLE_VOLTAGE = "disable voltage"
    QUICK_STOP = "quick stop"
    NONE = "none"  # a bit pattern that is no command (e.g. bit 7 held)


def decode_command(cw: int) -> Command:
    """The device control command in controlword bits 0-3 and 7 (fault reset is handled apart)."""
    if cw & 0x80:
        return Command.NONE
    if cw & 0x02 == 0:
        return Command.DISABLE_VOLTAGE
    if cw & 0x06 == 0x02:
        return Command.QUICK_STOP
    if cw & 0x07 == 0x06:
        return Command.SHUTDOWN
    if cw & 0x0F == 0x07:
        return Command.SWITCH_ON
    return Command.ENABLE_OPERATION  # 0x0F


class PowerStateMachine:
    def __init__(self) -> None:
        self.state = State.NOT_READY_TO_SWITCH_ON
        self.quick_stop_option = 2  # 0x605A
        self._last_cw = 0
        self.transitions: list[int] = []  # numbers of the transitions taken (for tests and traces)

    def _go(self, number: int, state: State) -> None:
        self.state = state
        self.transitions.append(number)

    def initialised(self) -> None:
        """Transition 1: self-test done after power-on/reset."""
        if self.state is State.NOT_READY_TO_SWITCH_ON:
            self._go(1, State.SWITCH_ON_DISABLED)

    def controlword(self, cw: int) -> None:
        rising_reset = bool(cw & 0x80) and not self._last_cw & 0x80
        self._last_cw = cw
        s = self.state
        if s is State.FAULT:
            if rising_reset:
                self._go(15, State.SWITCH_ON_DISABLED)
            return
        if s in (State.NOT_READY_TO_SWITCH_ON, State.FAULT_REACTION_ACTIVE):
            return
        cmd = decode_command(cw)
        if s is State.SWITCH_ON_DISABLED:
            if cmd is Command.SHUTDOWN:
                self._go(2, State.READY_TO_SWITCH_ON)
        elif s is State.READY_TO_SWITCH_ON:
            if cmd is Command.SWITCH_ON:
                self._go(3, State.SWITCHED_ON)
            elif cmd is Command.ENABLE_OPERATION:
                self._go(3, State.SWITCHED_ON)
                self._go(4, State.OPERATION_ENABLED)
            elif cmd in (Command.DISABLE_VOLTAGE, Command.QUICK_STOP):
                self._go(7, State.SWITCH_ON_DISABLED)
        elif s is State.SWITCHED_ON:
            if cmd is Command.ENABLE_OPERATION:
                self._go(4, State.OPERATION_ENABLED)
            elif cmd is Command.SHUTDOWN:
                self._go(6, State.READY_TO_SWITCH_ON)
            elif cmd in (Command.DISABLE_VOLTAGE, Command.QUICK_STOP):
                self._go(10, State.SWITCH_ON_DISABLED)
        elif s is State.OPERATION_ENABLED:
            if cmd is Command.SWITCH_ON:
                self._go(5, State.SWITCHED_ON)
            elif cmd is Command.SHUTDOWN:
                self._go(8, State.READY_TO_SWITCH_ON)
            elif cmd is Command.DISABLE_VOLTAGE:
                self._go(9, State.SWITCH_ON_DISABLED)
            elif cmd is Command.QUICK_STOP:
                self._go(11, State.QUICK_STOP_ACTIVE)
                if self.quick_stop_option == 0:  # disable drive function: coast, at once
                    self._go(12, State.SWITCH_ON_DISABLED)
        elif s is State.QUICK_STOP_ACTIVE:
            if cmd is Command.DISABLE_VOLTAGE:
                self._go(12, State.SWITCH_ON_DISABLED)
            elif cmd is Command.ENABLE_OPERATION and self.quick_stop_option >= 5:
                self._go(16, State.OPERATION_ENABLED)

    def fault(self) -> None:
        """Transition 13: a fault, from any state (one in FAULT or reacting to a fault stays)."""
        if self.state not in (State.FAULT, State.FAULT_REACTION_ACTIVE):
            self._go(13, State.FAULT_REACTION_ACTIVE)

    def update(self, stopped: bool) -> None:
        """Automatic transitions: end of a quick stop (12, options 1-4), of a fault reaction (14)."""
        if not stopped:
            return
        if self.state is State.FAULT_REACTION_ACTIVE:
            self._go(14, State.FAULT)
        elif self.state is State.QUICK_STOP_ACTIVE and 1 <= self.quick_stop_option <= 4:
            self._go(12, State.SWITCH_ON_DISABLED)

    @property
    def power_on(self) -> bool:
        """The motor is energised (torque can be produced)."""
        return self.state in (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE)

    def statusword(self) -> int:
        """Bits 0-6 of 0x6041 (the drive adds warning, remote, target reached, limits)."""
        sw = STATUS_BITS[self.state]
        if self.state is not State.NOT_READY_TO_SWITCH_ON:
            sw |= 0x10  # voltage enabled: the DC bus is always supplied in this model
        return sw


def state_from_statusword(sw: int) -> State | None:
    """Decode a statusword as a master does (CiA 402 masks 0x4F / 0x6F)."""
    for state, bits in STATUS_BITS.items():
        mask = 0x4F if state in (State.NOT_READY_TO_SWITCH_ON, State.SWITCH_ON_DISABLED,
                                  State.FAULT_REACTION_ACTIVE, State.FAULT) else 0x6F
        if sw & mask == bits & mask:
            return state
    return None
