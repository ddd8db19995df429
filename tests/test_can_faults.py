"""CAN and drive faults (hil/faults/can.py) on a stepped hub with the CiA 402 drive emulators."""

from __future__ import annotations

import numpy as np

from firmware_emulators.cia402.drive import Cia402Drive
from firmware_emulators.cia402.power import State
from hil.canbus.hub import CanHub, LocalNode
from hil.faults.can import KINDS, CanFaults, DriveOnBus
from hil.faults.fault import parse
from hil.faults.kind import registry

FAULTS = registry(KINDS)


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def one_drive(hub: CanHub, side: str, node_id: int) -> tuple[LocalNode, LocalNode, CanFaults]:
    """A drive's node (its frames sent by the test), a listener, and the faults on that side."""
    node, listener = hub.attach(), hub.attach()
    drive = DriveOnBus(node_id, node.number, Cia402Drive(node_id))
    return node, listener, CanFaults(hub, {side: drive}, np.random.default_rng(0))


def test_drop_loses_the_frames_with_its_id_while_it_lasts_and_no_others() -> None:
    clock = Clock()
    with CanHub(clock=clock, stepped=True) as hub:
        a, b = hub.attach(), hub.attach()
        faults = CanFaults(hub, {}, np.random.default_rng(0))
        drop = parse("can.drop@1+1:id=385", FAULTS)  # 0x181
        faults.start(drop)
        clock.t = 0.01
        a.send(0.0, 0x181, bytes(8))
        a.send(0.0, 0x281, bytes(8))
        hub.run_bus()
        assert [f.can_id for f in b.receive(until=1.0)] == [0x281]
        faults.end(drop)
        clock.t = 0.02
        a.send(0.011, 0x181, bytes(8))
        hub.run_bus()
        assert [f.can_id for f in b.receive(until=1.0)] == [0x181]


def test_drop_with_a_probability_loses_about_that_share() -> None:
    clock = Clock()
    with CanHub(clock=clock, stepped=True) as hub:
        a, b = hub.attach(), hub.attach()
        CanFaults(hub, {}, np.random.default_rng(3)).start(parse("can.drop@0+9:p=0.25", FAULTS))
        for i in range(2000):
            a.send(i * 1e-3, 0x181, bytes(8))
        clock.t = 10.0
        hub.run_bus()
        assert abs(len(b.receive(until=20.0)) - 1500) < 80


def test_a_drive_that_trips_sends_its_emcy_and_latches_the_fault() -> None:
    clock = Clock()
    with CanHub(clock=clock, stepped=True) as hub:
        drive = Cia402Drive(1)
        node = hub.attach()
        faults = CanFaults(hub, {"left": DriveOnBus(1, node.number, drive)}, np.random.default_rng(0))
        drive.step(1.0, [])  # booted: pre-operational, its EMCY producer on
        faults.start(parse("drive.emcy@2:target=left,code=following_error", FAULTS))
        emcy = [f for f in drive.step(2.0, []) if f.can_id == 0x80 + 1]
        assert len(emcy) == 1 and int.from_bytes(emcy[0].data[:2], "little") == 0x8611
        assert drive.store[(0x603F, 0)] == 0x8611  # latched: the error code object holds it
        assert drive.power.state in (State.FAULT, State.FAULT_REACTION_ACTIVE)


def test_bus_off_silences_a_drive_until_the_fault_ends() -> None:
    clock = Clock()
    with CanHub(clock=clock, stepped=True) as hub:
        node, listener, faults = one_drive(hub, "left", 1)
        off = parse("can.busoff@1+1:target=left", FAULTS)
        faults.start(off)
        clock.t = 0.01
        node.send(0.0, 0x701, b"\x05")
        hub.run_bus()
        assert [f.can_id for f in listener.receive(until=1.0) if not f.error] == []
        assert hub.stats.bus_off_discarded == 1
        faults.end(off)
        clock.t = 0.02
        node.send(0.011, 0x701, b"\x05")
        hub.run_bus()
        assert [f.can_id for f in listener.receive(until=1.0) if not f.error] == [0x701]


def test_a_lost_heartbeat_takes_only_the_heartbeat() -> None:
    clock = Clock()
    with CanHub(clock=clock, stepped=True) as hub:
        node, listener, faults = one_drive(hub, "right", 2)
        faults.start(parse("drive.heartbeat@0+5:target=right", FAULTS))
        clock.t = 0.01
        node.send(0.0, 0x702, b"\x05")
        node.send(0.0, 0x182, bytes(4))
        hub.run_bus()
        assert [f.can_id for f in listener.receive(until=1.0)] == [0x182]
