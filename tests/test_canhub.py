"""The virtual CAN bus: python-can socketcand clients through the hub (and the hub as a CLI process)."""

from __future__ import annotations

import itertools
import logging
import re
import subprocess
import sys
import time
from collections.abc import Iterator

import can
import pytest

from conftest import lead_hil, project_env
from hil.canbus.hub import CanHub, Corrupt, Delay, Drop, Fate, MemoryRecorder, NodeState, bus_config
from hil.canbus.wire import wire_time

# python-can's socketcand client warns whenever TCP splits a frame: noise, not an error
logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)


@pytest.fixture
def hub() -> Iterator[CanHub]:
    with CanHub() as h:
        yield h


def join(hub: CanHub, n: int) -> list[can.BusABC]:
    buses = [can.Bus(**bus_config(hub.port)) for _ in range(n)]
    time.sleep(0.1)  # past the hub's join hold
    return buses


def msg(can_id: int, data: bytes = b"", extended: bool = False) -> can.Message:
    return can.Message(arbitration_id=can_id, data=data, is_extended_id=extended)


def drain(bus: can.BusABC, n: int, timeout: float = 5.0) -> list[can.Message]:
    out: list[can.Message] = []
    end = time.monotonic() + timeout
    while len(out) < n and time.monotonic() < end:
        m = bus.recv(0.1)
        if m is not None:
            out.append(m)
    return out


def test_relays_to_every_other_client_with_bus_time(hub: CanHub) -> None:
    rec = MemoryRecorder()
    hub.add_recorder(rec)
    a, b, c = join(hub, 3)
    try:
        a.send(msg(0x123, b"\x01\x02"))
        a.send(msg(0x1ABCDEF, b"", extended=True))
        a.send(msg(0x7FF, bytes(range(8))))
        for rx in (b, c):
            got = drain(rx, 3)
            assert [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in got] == [
                (0x123, False, b"\x01\x02"), (0x1ABCDEF, True, b""), (0x7FF, False, bytes(range(8)))]
            assert [m.timestamp for m in got] == pytest.approx([f.end for f in rec.frames], abs=1e-6)
        assert a.recv(0.2) is None  # no self-echo
        for f in rec.frames:
            assert f.fate is Fate.RELAYED
            assert f.end - f.start == pytest.approx(wire_time(f.can_id, f.data, 1_000_000, f.extended))
        assert all(x.end <= y.start for x, y in itertools.pairwise(rec.frames))
    finally:
        for bus in (a, b, c):
            bus.shutdown()


def test_a_waiting_frame_with_a_lower_id_wins_arbitration(hub: CanHub) -> None:
    a, b, c = join(hub, 3)
    try:
        for _ in range(200):  # 200 eight-byte frames keep the modelled 1 Mbit/s bus busy for ~25 ms
            a.send(msg(0x300, bytes(8)))
        b.send(msg(0x100, b"\x01"))
        ids = [m.arbitration_id for m in drain(c, 201)]
        assert len(ids) == 201
        assert ids.index(0x100) < 150  # it did not wait for a's queue to empty
        assert hub.stats.max_queue > 1
    finally:
        for bus in (a, b, c):
            bus.shutdown()


SENDER = """
import sys, time, can
bus = can.Bus(interface="socketcand", host="127.0.0.1", port=int(sys.argv[1]), channel="can0",
              tcp_tune=True)
time.sleep(0.2)
n, rate = int(sys.argv[2]), float(sys.argv[3])
can_id, size = (int(sys.argv[4], 16), int(sys.argv[5])) if len(sys.argv) > 4 else (0x181, 2)
t0 = time.perf_counter()
for i in range(n):
    while time.perf_counter() < t0 + i / rate:
        time.sleep(0.0005)
    data = i.to_bytes(2, "little") + bytes(size - 2)
    bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))
print(n / (time.perf_counter() - t0))
time.sleep(0.5)
bus.shutdown()
"""


@pytest.fixture(scope="module")
def fast_sender() -> tuple[float, list[int], CanHub, MemoryRecorder]:
    """A sender process at 8000 frames/s (2-byte frames: about 54 % of 1 Mbit/s), a receiver here: the
    rate the sender kept, the payloads received in order, the hub and its record."""
    with CanHub() as hub:
        rec = MemoryRecorder()
        hub.add_recorder(rec)
        (b,) = join(hub, 1)
        n = 8000
        sender = subprocess.Popen([sys.executable, "-c", SENDER, str(hub.port), str(n), "8000"],
                                  env=project_env(), stdout=subprocess.PIPE, text=True)
        try:
            got = drain(b, n, timeout=60)
            out, _ = sender.communicate(timeout=60)
        finally:
            sender.kill()
            b.shutdown()
    return float(out), [int.from_bytes(m.data, "little") for m in got], hub, rec


@pytest.mark.slow
def test_lossless_and_in_order_from_a_fast_sender(
        fast_sender: tuple[float, list[int], CanHub, MemoryRecorder]) -> None:
    _, got, hub, rec = fast_sender
    assert got == list(range(8000))
    assert hub.stats.relayed == 8000 and len(rec.frames) == 8000
    assert [f.fate for f in rec.frames] == [Fate.RELAYED] * 8000


@pytest.mark.slow
@pytest.mark.pace
def test_the_fast_sender_kept_8000_frames_per_second(
        fast_sender: tuple[float, list[int], CanHub, MemoryRecorder]) -> None:
    assert fast_sender[0] > 7000  # else the hub was not shown lossless at that rate


@pytest.mark.slow
def test_a_burst_from_several_clients_that_fills_the_bus_loses_no_frame(hub: CanHub) -> None:
    """4 sender processes x 2000 8-byte frames/s: 8000 frames/s, about 100 % of the 1 Mbit/s bus model.
    Frames queue for the bus (as on a real one); every one arrives, each sender's in its order.
    bench/bench_can.py --burst measures the same for longer (docs/can.md)."""
    rec = MemoryRecorder()
    hub.add_recorder(rec)
    (b,) = join(hub, 1)
    n, ids = 2000, (0x181, 0x182, 0x281, 0x282)
    senders = [subprocess.Popen([sys.executable, "-c", SENDER, str(hub.port), str(n), "2000", f"{i:X}", "8"],
                                env=project_env(), stdout=subprocess.PIPE, text=True) for i in ids]
    try:
        got = drain(b, 4 * n, timeout=60)
        for p in senders:
            p.communicate(timeout=30)
        per_sender = {i: [int.from_bytes(bytes(m.data[:2]), "little") for m in got if m.arbitration_id == i]
                      for i in ids}
        assert per_sender == {i: list(range(n)) for i in ids}
        assert hub.stats.relayed == 4 * n and hub.stats.max_queue > 1
        assert all(x.end <= y.start for x, y in itertools.pairwise(rec.frames))
    finally:
        for p in senders:
            p.kill()
        b.shutdown()


def test_fault_hooks(hub: CanHub) -> None:
    rec = MemoryRecorder()
    hub.add_recorder(rec)
    a, b = join(hub, 2)
    try:
        hub.add_fault(Drop(), match=lambda _s, can_id, _d: can_id == 0x201)
        hub.add_fault(Delay(0.2), match=lambda _s, can_id, _d: can_id == 0x202)
        hub.add_fault(Corrupt(), match=lambda _s, can_id, _d: can_id == 0x203)
        for i in (1, 2, 3, 4):
            a.send(msg(0x200 + i, bytes([i])))
        got = drain(b, 3)
        assert [(m.is_error_frame, m.arbitration_id if not m.is_error_frame else None) for m in got] == [
            (True, None), (False, 0x204), (False, 0x202)]  # 203 is a CRC error, 202 comes late, 201 never
        err = drain(a, 1)
        assert err and err[0].is_error_frame  # the sender sees its frame fail too
        fates = {f.can_id: f.fate for f in rec.frames}
        assert fates == {0x201: Fate.DROPPED, 0x202: Fate.RELAYED, 0x203: Fate.CORRUPTED, 0x204: Fate.RELAYED}
        assert hub.stats.dropped == 1 and hub.stats.corrupted == 1
        a.send(msg(0x201, b"\x01"))  # the drop rule was for one frame only
        assert drain(b, 1)[0].arbitration_id == 0x201

        hub.error_frame()
        assert drain(a, 1)[0].is_error_frame and drain(b, 1)[0].is_error_frame
    finally:
        a.shutdown()
        b.shutdown()


def test_error_passive_and_bus_off(hub: CanHub) -> None:
    rec = MemoryRecorder()
    hub.add_recorder(rec)
    a, b = join(hub, 2)
    try:
        a.send(msg(0x181, b"\x01"))
        drain(b, 1)
        node = hub.client_sending(0x181)
        assert node is not None
        hub.set_node_state(node, NodeState.ERROR_PASSIVE)
        assert drain(a, 1)[0].is_error_frame  # the node learns of its state
        a.send(msg(0x181, b"\x02"))
        assert bytes(drain(b, 1)[0].data) == b"\x02"  # still on the bus
        f = rec.frames[-1]
        assert f.end - f.start == pytest.approx(wire_time(0x181, b"\x02", 1_000_000) + 8e-6)

        hub.set_node_state(node, NodeState.BUS_OFF)
        assert drain(a, 1)[0].is_error_frame  # told before it goes silent
        a.send(msg(0x181, b"\x03"))
        b.send(msg(0x222, b"\x04"))
        assert b.recv(0.3) is None and a.recv(0.3) is None  # it neither sends nor receives
        assert rec.frames[-2].fate is Fate.BUS_OFF and hub.stats.bus_off_discarded == 1
        hub.set_node_state(node, NodeState.ERROR_ACTIVE)
        a.send(msg(0x181, b"\x05"))
        assert bytes(drain(b, 1)[0].data) == b"\x05"
    finally:
        a.shutdown()
        b.shutdown()


def test_garbage_from_a_client_is_counted_not_fatal(hub: CanHub) -> None:
    import socket

    a, b = join(hub, 2)
    raw = socket.create_connection(("127.0.0.1", hub.port))
    try:
        assert raw.recv(16) == b"< hi >"
        raw.sendall(b"< open can0 >")
        assert raw.recv(16) == b"< ok >"
        raw.sendall(b"< rawmode >")
        assert raw.recv(16) == b"< ok >"
        raw.sendall(b"xx< send 123 >< send 800 1 1 >< bogus >< send 12 2 1 2 >")
        assert [m.arbitration_id for m in drain(a, 1)] == [0x012]
        b.send(msg(0x100))  # the bus goes on
        assert [m.arbitration_id for m in drain(a, 1)] == [0x100]
        assert hub.stats.malformed == 3
    finally:
        raw.close()
        a.shutdown()
        b.shutdown()


def test_cli_prints_its_port_and_relays() -> None:
    proc = subprocess.Popen(lead_hil("can-hub"), env=project_env(), stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        port = int(re.fullmatch(r"CAN hub on 127\.0\.0\.1:(\d+)\n", line).group(1))  # type: ignore[union-attr]
        a = can.Bus(**bus_config(port))
        b = can.Bus(**bus_config(port))
        time.sleep(0.1)
        a.send(msg(0x080))
        assert drain(b, 1)[0].arbitration_id == 0x080
        a.shutdown()
        b.shutdown()
    finally:
        proc.terminate()
        assert proc.wait(10) == 0
