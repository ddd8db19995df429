"""The hub's in-process nodes (what the rig's drives use): frames handed in with their own bus time are
arbitrated and timed like any other, reach socket clients and come back from them."""

from __future__ import annotations

import can

from hil.canhub import CanHub, MemoryRecorder, bus_config
from hil.canwire import wire_time


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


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
            for _ in range(200):  # the hub's thread runs the bus for what a socket client sends
                got = node.receive(until=2.0)
                if got:
                    break
                bus.recv(timeout=0.01)
            assert [(f.can_id, f.start) for f in got] == [(0x601, 1.0)]
            node.send(1.5, 0x581, b"\x43\x00\x10\x00\x92\x01\x02\x00")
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
