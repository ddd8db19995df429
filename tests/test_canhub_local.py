"""The hub's in-process nodes (what the rig's drives use): frames handed in with their own bus time are
arbitrated and timed like any other, reach socket clients and come back from them."""

from __future__ import annotations

import time

import can

from hil.canbus.hub import CanHub, MemoryRecorder, bus_config
from hil.canbus.wire import arbitration_key, wire_time


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def wait_arrivals(hub: CanHub, n: int) -> None:
    """Until the hub's thread has taken in n frames from its socket clients."""
    deadline = time.monotonic() + 5
    while hub.arrivals < n and time.monotonic() < deadline:
        time.sleep(0.001)
    assert hub.arrivals == n


def test_local_nodes_are_arbitrated_and_timed_by_the_bus_times_they_give() -> None:
    clock = Clock()
    with CanHub(clock=clock, stepped=True) as hub:
        rec = MemoryRecorder()
        hub.add_recorder(rec)
        a, b, listener = hub.attach(), hub.attach(), hub.attach()
        clock.t = 0.010
        a.send(0.005, 0x202, bytes(6))
        b.send(0.005, 0x201, bytes(6))  # the same instant, a lower ID: wins arbitration
        a.send(0.005, 0x080, b"")  # a's own queue is sent in order: after its 0x202
        hub.run_bus()
        got = listener.receive(until=0.010)
    assert [f.can_id for f in got] == [0x201, 0x202, 0x080]
    t = 0.005
    for f in got:
        assert f.start == t and f.end == t + wire_time(f.can_id, f.data, hub.bitrate)
        t = f.end
    assert [f.can_id for f in rec.frames] == [0x201, 0x202, 0x080]
    assert [f.can_id for f in a.receive(until=1.0)] == [0x201]  # no self-echo
    assert listener.receive(until=1.0) == []


def test_local_nodes_and_socket_clients_hear_each_other() -> None:
    clock = Clock()
    with CanHub(clock=clock, stepped=True) as hub:
        node = hub.attach()
        with can.Bus(**bus_config(hub.port)) as bus:
            clock.t = 1.0
            bus.send(can.Message(arbitration_id=0x601, data=b"\x40\x00\x10\x00\x00\x00\x00\x00",
                                 is_extended_id=False))
            wait_arrivals(hub, 1)
            clock.t = 1.5  # a stepped bus starts a frame once its clock has passed the frame's start
            hub.run_bus()
            got = node.receive(until=2.0)
            assert [(f.can_id, f.start) for f in got] == [(0x601, 1.0)]
            node.send(1.5, 0x581, b"\x43\x00\x10\x00\x92\x01\x02\x00")
            clock.t = 1.6
            hub.run_bus()
            msg = bus.recv(timeout=2.0)
            while msg is not None and msg.is_error_frame:
                msg = bus.recv(timeout=2.0)
    assert msg is not None and msg.arbitration_id == 0x581
    assert msg.timestamp == round(1.5 + wire_time(0x581, bytes(msg.data), hub.bitrate), 6)


def test_an_injected_error_frame_reaches_local_nodes() -> None:
    clock = Clock()
    with CanHub(clock=clock, stepped=True) as hub:
        node = hub.attach()
        clock.t = 0.5
        hub.error_frame()
        got = node.receive(until=1.0)
    assert len(got) == 1 and got[0].error


def test_a_socket_frame_arriving_between_two_nodes_sends_changes_no_order() -> None:
    """The rig's drives hand in their frames one after the other; a frame reaching the hub's thread from
    a socket client meanwhile (the core, held) must not start the first drive's frames before the
    second drive's are in (issue 13: 0x281 left before 0x182 at one bus time in one run of five)."""
    clock = Clock()
    with CanHub(clock=clock, stepped=True) as hub, can.Bus(**bus_config(hub.port)) as core:
        hub.hold = True
        left, right, listener = hub.attach(), hub.attach(), hub.attach()
        clock.t = 0.010
        left.send(0.005, 0x181, bytes(6))
        left.send(0.005, 0x281, bytes(6))
        core.send(can.Message(arbitration_id=0x201, data=bytes(6), is_extended_id=False))
        wait_arrivals(hub, 1)
        right.send(0.005, 0x182, bytes(6))
        right.send(0.005, 0x282, bytes(6))
        hub.run_bus()
        assert [f.can_id for f in listener.receive(until=0.010)] == [0x181, 0x182, 0x281, 0x282]


def test_frames_released_at_an_instant_meet_the_nodes_frames_of_that_instant_in_arbitration() -> None:
    """The core's held frames released at a cycle boundary start at the rig's next run_bus, in
    arbitration with a lower ID handed in for the same bus time after the release."""
    clock = Clock()
    with CanHub(clock=clock, stepped=True) as hub, can.Bus(**bus_config(hub.port)) as core:
        hub.hold = True
        drive, listener = hub.attach(), hub.attach()
        core.send(can.Message(arbitration_id=0x201, data=bytes(6), is_extended_id=False))
        wait_arrivals(hub, 1)
        clock.t = 0.020
        assert hub.release() == 1
        first = 0.020 + wire_time(0x181, bytes(6), hub.bitrate)
        assert hub.next_local_delivery(0.020) == 0.020 + wire_time(0x201, bytes(6), hub.bitrate)
        drive.send(0.020, 0x181, bytes(6))
        assert hub.next_local_delivery(0.020) == first  # foreseen before it starts
        hub.run_bus()
        assert [(f.can_id, f.start) for f in listener.receive(until=1.0)] == [(0x181, 0.020)]
        clock.t = first  # the bus is free again: the released frame starts
        hub.run_bus()
        assert [(f.can_id, f.start) for f in listener.receive(until=1.0)] == [(0x201, first)]


def test_arbitration_key_orders_as_the_arbitration_field_does() -> None:
    assert arbitration_key(0x100, False) < arbitration_key(0x100 << 18 | 5, True)  # dominant IDE
    assert arbitration_key(0x0FF << 18 | 0x3FFFF, True) < arbitration_key(0x100, False)  # base bits
    assert arbitration_key(0x100 << 18 | 1, True) < arbitration_key(0x100 << 18 | 2, True)
