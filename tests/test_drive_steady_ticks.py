"""The drive's steady velocity-loop ticks (Cia402Drive._steady_ticks, on locals) against the same drive
ticking one `_tick` at a time: the same doubles in the motor and the same frames, through CSV and PV,
torque limiting, following-error and over-current faults, heartbeats and a quick stop."""

from __future__ import annotations

import struct

from hypothesis import example, given, settings
from hypothesis import strategies as st

from core.protocols import canopen as co
from firmware_emulators.can_device import CanFrame
from firmware_emulators.cia402 import Cia402Drive

NODE = 2
DT = 1.0 / 240.0  # the rig's physics step: 4 ticks and a bit between two steps
RPDO1 = co.RPDO_BASE[0] + NODE


def reference(drive: Cia402Drive) -> Cia402Drive:
    """The drive with its fast path off: every tick through `_tick`."""
    drive._steady_ticks = lambda to, due: 0  # type: ignore[method-assign]
    return drive


def state(d: Cia402Drive) -> tuple[object, ...]:
    m = d.motor
    return (m.omega, m.angle, m.torque, m.demand, m.limited, m._integral, d._tick_t, d._following_for,
            d._limited_for, d.power.state, dict(d.store.values))


def frames(out: list[CanFrame]) -> list[tuple[float, int, bytes]]:
    return [(f.t, f.can_id, f.data) for f in out]


# per step: the wheel's load (N m), the motor's speed as the world sets it (rad/s; None: left to the
# motor), the frames sent
Step = tuple[float, float | None, list[tuple[int, bytes]]]
Command = tuple[int, float, float | None, int, int]


def sdo(index: int, sub: int, value: bytes) -> list[tuple[int, bytes]]:
    return [(co.SDO_RX_BASE + NODE, co.sdo_download_request(index, sub, value))]


def configure(mode: int, heartbeat_ms: int, tpdo_type: int,
              window: int = 2_000_000) -> list[list[tuple[int, bytes]]]:
    """Per step: NMT start, the mode, heartbeat, both TPDOs' transmission type (the core sets 1: at each
    SYNC; the EDS has 255: on change) and the following-error window (wide: over-current trips first) by
    SDO, then shutdown, switch on, enable by RPDO1."""
    return [[co.nmt(co.NmtCommand.START, 0)], sdo(0x6060, 0, bytes([mode])),
            sdo(0x2001, 0, struct.pack("<I", window)),
            sdo(0x1017, 0, struct.pack("<H", heartbeat_ms)), sdo(0x1800, 2, bytes([tpdo_type])),
            sdo(0x1801, 2, bytes([tpdo_type])),
            *([(RPDO1, struct.pack("<Hi", cw, 0)), (co.SYNC_ID, b"")] for cw in (0x06, 0x07, 0x0F))]


@settings(max_examples=40)
@given(mode=st.sampled_from([9, 3]), heartbeat_ms=st.sampled_from([0, 7, 100]),
       tpdo_type=st.sampled_from([1, 255]), window=st.sampled_from([2_000_000, 2**31 - 1]),
       commands=st.lists(st.tuples(st.integers(-9_000_000, 9_000_000), st.floats(-80.0, 80.0),
                                   st.none() | st.floats(-80.0, 80.0),
                                   st.sampled_from([0x0F, 0x0F, 0x0F, 0x02, 0x06]), st.integers(1, 80)),
                         min_size=1, max_size=6))
# a load the motor cannot hold: torque-limited throughout, over-current after 200 ms
@example(mode=9, heartbeat_ms=7, tpdo_type=1, window=2**31 - 1, commands=[(100_000, 80.0, None, 0x0F, 80)])
# the world holds the wheel still under a high target: following error after 100 ms
@example(mode=9, heartbeat_ms=0, tpdo_type=1, window=2_000_000, commands=[(8_000_000, 0.0, 0.0, 0x0F, 40)])
def test_steady_ticks_are_the_ticks_one_at_a_time(mode: int, heartbeat_ms: int, tpdo_type: int, window: int,
                                                  commands: list[Command]) -> None:
    """Each command: a target velocity (increments/s) and controlword by RPDO1 with a SYNC, then `steps`
    physics steps at a wheel load (N m) with the motor's speed set by the world (rad/s) before each."""
    fast, slow = Cia402Drive(NODE), reference(Cia402Drive(NODE))
    t = 0.1
    plan: list[Step] = [(0.0, None, f) for f in configure(mode, heartbeat_ms, tpdo_type, window)]
    for velocity, load, omega, cw, steps in commands:
        plan.append((load, omega, [(RPDO1, struct.pack("<Hi", cw, velocity)), (co.SYNC_ID, b"")]))
        plan += [(load, omega, [])] * steps
    for load, omega, sent in plan:
        t += DT
        outs = []
        for d in (fast, slow):
            d.set_truth(load)
            if omega is not None:
                d.motor.omega = omega
            outs.append(frames(d.step(t, [CanFrame(t - DT / 2, i, data) for i, data in sent])))
        assert outs[0] == outs[1]
        assert state(fast) == state(slow)


def test_the_fast_path_runs_in_a_steady_csv_run() -> None:
    """Not a test of a path that never runs: enabled in CSV with the core's TPDOs, most ticks are steady."""
    d = Cia402Drive(NODE)
    ran = []
    steady = d._steady_ticks

    def counted(to: float, due: float | None) -> int:
        ran.append(n := steady(to, due))
        return n

    d._steady_ticks = counted  # type: ignore[method-assign]
    t = 0.1
    for sent in [*configure(9, 0, 1), *[[(RPDO1, struct.pack("<Hi", 0x0F, 100_000))]] * 20]:
        t += DT
        d.step(t, [CanFrame(t - DT / 2, i, data) for i, data in sent])
    assert sum(ran) > 0.8 * (t - 0.1) / 0.001
