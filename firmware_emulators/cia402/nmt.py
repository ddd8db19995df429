"""NMT slave (CiA 301): boot-up, the four states, resets, and the heartbeat producer (0x1017)."""

from __future__ import annotations

from core.protocols.canopen import NmtCommand, NmtState


class NmtSlave:
    """`state` is None while the node boots; `boot_delay` later it sends boot-up and is PRE-OPERATIONAL.

    The delay stands for a real node's initialisation, and lets a master arm its boot-up listener
    after sending a reset (canopen's `wait_for_bootup` would otherwise miss a reply sent at once).
    """

    def __init__(self, boot_delay: float = 0.05) -> None:
        self.boot_delay = boot_delay
        self.state: NmtState | None = None
        self._boot_at = boot_delay
        self._next_heartbeat: float | None = None

    def power_on(self, t: float) -> None:
        self.state, self._boot_at, self._next_heartbeat = None, t + self.boot_delay, None

    def command(self, t: float, cmd: NmtCommand) -> str | None:
        """Apply a received command; returns 'node' or 'communication' when the node must reset."""
        if self.state is None:
            return None
        if cmd is NmtCommand.RESET_NODE:
            self.power_on(t)
            return "node"
        if cmd is NmtCommand.RESET_COMMUNICATION:
            self.power_on(t)
            return "communication"
        self.state = {NmtCommand.START: NmtState.OPERATIONAL, NmtCommand.STOP: NmtState.STOPPED,
                      NmtCommand.ENTER_PRE_OPERATIONAL: NmtState.PRE_OPERATIONAL}[cmd]
        return None

    def heartbeat_period_changed(self, t: float, period_ms: int) -> None:
        self._next_heartbeat = t + period_ms / 1000.0 if period_ms else None

    def poll(self, t: float, period_ms: int) -> list[NmtState]:
        """States to announce at time t: the boot-up message (BOOTUP), then heartbeats."""
        out: list[NmtState] = []
        if self.state is None:
            if t >= self._boot_at:
                self.state = NmtState.PRE_OPERATIONAL
                out.append(NmtState.BOOTUP)
                self.heartbeat_period_changed(t, period_ms)
            return out
        if self._next_heartbeat is not None and t >= self._next_heartbeat:
            out.append(self.state)
            self._next_heartbeat += period_ms / 1000.0
            if self._next_heartbeat <= t:  # a late step: no burst of stale heartbeats
                self._next_heartbeat = t + period_ms / 1000.0
        return out

    def next_event(self) -> float | None:
        return self._boot_at if self.state is None else self._next_heartbeat
