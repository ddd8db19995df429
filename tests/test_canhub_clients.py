"""Misbehaving clients of the CAN hub: each costs that client its connection (or its command), never the
bus. Real sockets, real python-can socketcand clients, the real hub."""

from __future__ import annotations

import logging
import resource
import socket
import threading
import time
from collections.abc import Iterator

import can
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil.canbus.hub import BusFrame, CanHub, MemoryRecorder, bus_config

logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)


@pytest.fixture
def hub() -> Iterator[CanHub]:
    with CanHub() as h:
        yield h


def pair(hub: CanHub) -> tuple[can.BusABC, can.BusABC]:
    a, b = can.Bus(**bus_config(hub.port)), can.Bus(**bus_config(hub.port))
    time.sleep(0.1)  # past the hub's join hold
    return a, b


def exchange(a: can.BusABC, b: can.BusABC, n: int = 5, can_id: int = 0x181) -> list[bytes]:
    """a sends n frames; what b receives of them (its data), in order."""
    for i in range(n):
        a.send(can.Message(arbitration_id=can_id, data=bytes([i]), is_extended_id=False))
    got: list[bytes] = []
    end = time.monotonic() + 5.0
    while len(got) < n and time.monotonic() < end:
        m = b.recv(0.1)
        if m is not None and not m.is_error_frame and m.arbitration_id == can_id:
            got.append(bytes(m.data))
    return got


def raw_client(hub: CanHub, handshake: bool = True) -> socket.socket:
    s = socket.create_connection(("127.0.0.1", hub.port))
    assert s.recv(16) == b"< hi >"
    if handshake:
        for cmd in (b"< open can0 >", b"< rawmode >"):
            s.sendall(cmd)
            assert s.recv(16) == b"< ok >"
    return s


def assert_bus_alive(hub: CanHub) -> None:
    assert hub.failure is None
    a, b = pair(hub)  # a new client's handshake still works
    try:
        assert exchange(a, b) == [bytes([i]) for i in range(5)]
    finally:
        a.shutdown()
        b.shutdown()


def test_a_client_that_leaves_before_its_answers_costs_the_bus_nothing(hub: CanHub) -> None:
    for _ in range(3):
        s = socket.create_connection(("127.0.0.1", hub.port))
        s.recv(16)
        s.sendall(b"< open can0 >" * 2)
        s.close()
    time.sleep(0.2)
    assert_bus_alive(hub)


def test_a_client_that_floods_commands_and_leaves_costs_the_bus_nothing(hub: CanHub) -> None:
    s = socket.create_connection(("127.0.0.1", hub.port))
    s.recv(16)
    s.setblocking(False)
    payload, sent = b"< open can0 >" * 262_144, 0
    end = time.monotonic() + 1.0
    while sent < len(payload) and time.monotonic() < end:
        try:
            sent += s.send(payload[sent:])
        except BlockingIOError:
            time.sleep(0.01)
    s.close()
    time.sleep(0.2)
    assert_bus_alive(hub)


@pytest.mark.slow
def test_a_client_that_never_reads_is_disconnected_and_the_bus_goes_on() -> None:
    with CanHub(bitrate=1_000_000_000) as hub:  # a fast bus model: the silent client's backlog grows fast
        silent = raw_client(hub)
        sender = raw_client(hub)
        a, b = pair(hub)
        burst = b"< send 300 8 0 0 0 0 0 0 0 0 >" * 5000
        try:
            deadline = time.monotonic() + 30
            while hub.stats.disconnected == 0 and time.monotonic() < deadline:
                sender.sendall(burst)
                while sender.recv(65536, socket.MSG_DONTWAIT) if select_ready(sender) else b"":
                    pass
                while b.recv(0) is not None or a.recv(0) is not None:
                    pass
            assert hub.stats.disconnected >= 1  # the silent one (a, b and sender read)
            while b.recv(0.2) is not None:
                pass
            assert exchange(a, b) == [bytes([i]) for i in range(5)]
            assert hub.failure is None
        finally:
            silent.close()
            sender.close()
            a.shutdown()
            b.shutdown()


def select_ready(s: socket.socket) -> bool:
    import select

    return bool(select.select([s], [], [], 0)[0])


def test_more_connections_than_select_can_watch_are_refused_not_fatal(hub: CanHub) -> None:
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if hard < 4096:
        pytest.skip("needs 4096 file descriptors (the hub and its clients share this process)")
    resource.setrlimit(resource.RLIMIT_NOFILE, (max(soft, 4096), hard))
    socks = []
    try:
        for _ in range(1100):
            socks.append(socket.create_connection(("127.0.0.1", hub.port)))
        time.sleep(0.5)
        assert hub.failure is None
        assert hub.stats.refused >= 1100 - CanHub.MAX_CLIENTS
        for s in socks:
            s.close()
        socks.clear()
        time.sleep(0.5)
        assert_bus_alive(hub)
    finally:
        for s in socks:
            s.close()
        resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))


def vm_rss() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise AssertionError("no VmRSS")


def test_a_command_without_its_end_is_dropped_in_bounded_memory(hub: CanHub) -> None:
    s = raw_client(hub)
    a, b = pair(hub)
    try:
        before = vm_rss()
        chunk = b"<" + b"x" * (1 << 20)
        for _ in range(64):
            s.sendall(chunk[1:] if _ else chunk)
        s.sendall(b"< send 123 1 7 >")
        got = None
        end = time.monotonic() + 10
        while got is None and time.monotonic() < end:
            got = b.recv(0.1)
        assert got is not None and got.arbitration_id == 0x123 and bytes(got.data) == b"\x07"
        assert vm_rss() - before < 16 << 20  # 64 MiB sent; the hub keeps at most a command's worth
        assert hub.stats.garbage_bytes >= 64 << 20
        assert exchange(a, b) == [bytes([i]) for i in range(5)]
    finally:
        s.close()
        a.shutdown()
        b.shutdown()


REFUSED = [b"< send -5 0 >", b"< send -7FF 1 1 >", b"< send 800 0 >", b"< send 20000000 0 >",
           b"< send +12 0 >", b"< send 1_0 0 >", b"< send 0x1 0 >", b"< send 123 9 0 0 0 0 0 0 0 0 0 >",
           b"< send 123 2 1 >", b"< send 123 1 1 2 >", b"< send 123 1 1FF >", b"< send 123 1 zz >",
           b"< send 123 1 -1 >", b"< send 123 >", b"< send >", b"< bogus >"]


def test_out_of_range_or_malformed_sends_are_refused_to_their_sender_and_never_relayed(hub: CanHub) -> None:
    rec = MemoryRecorder()
    hub.add_recorder(rec)
    s = raw_client(hub)
    a, b = pair(hub)
    try:
        for cmd in REFUSED:
            s.sendall(cmd)
            answer = s.recv(256)
            assert answer.startswith(b"< error ") and answer.endswith(b" >"), (cmd, answer)
        s.sendall(b"< send 7FF 2 a 0B >< send 1FFFFFFF 0 >")
        got = [b.recv(2.0) for _ in range(2)]
        assert [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in got if m is not None] == [
            (0x7FF, False, b"\x0a\x0b"), (0x1FFFFFFF, True, b"")]
        assert b.recv(0.2) is None and a.recv(0) is not None  # nothing else was relayed
        assert hub.stats.malformed == len(REFUSED)
        assert all(0 <= f.can_id <= 0x1FFFFFFF for f in rec.frames) and len(rec.frames) == 2
    finally:
        s.close()
        a.shutdown()
        b.shutdown()


def test_a_full_transmit_queue_refuses_the_frame_to_its_sender() -> None:
    with CanHub(bitrate=10_000) as hub:  # 10 kbit/s: a 1-byte frame holds the bus for about 5 ms
        s = raw_client(hub)
        try:
            n = CanHub.MAX_TX_QUEUE + 1000  # the bus takes about 180 of them a second
            s.sendall(b"< send 123 1 1 >" * n)
            s.settimeout(5.0)
            answers = b""
            end = time.monotonic() + 5
            while answers.count(b"< error ") < 500 and time.monotonic() < end:
                answers += s.recv(65536)
            assert answers.count(b"< error transmit queue full >") >= 500
            assert hub.stats.tx_full >= 500
            while hub.stats.received + hub.stats.tx_full < n and time.monotonic() < end:
                time.sleep(0.01)
            assert hub.stats.received + hub.stats.tx_full == n  # every command either queued or refused
            assert hub.stats.max_queue == CanHub.MAX_TX_QUEUE and hub.failure is None
        finally:
            s.close()


class FailingRecorder:
    def record(self, frame: BusFrame) -> None:
        raise OSError(28, "No space left on device")


def test_the_hubs_thread_never_dies_silently(hub: CanHub) -> None:
    hub.add_recorder(FailingRecorder())
    a, b = pair(hub)
    try:
        a.send(can.Message(arbitration_id=0x100, data=b"", is_extended_id=False))
        assert hub.dead.wait(5.0)
        assert isinstance(hub.failure, OSError)
    finally:
        a.shutdown()
        b.shutdown()


@pytest.fixture(scope="module")
def shared_hub() -> Iterator[tuple[CanHub, can.BusABC, can.BusABC]]:
    with CanHub() as h:
        a, b = pair(h)
        yield h, a, b
        a.shutdown()
        b.shutdown()


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(garbage=st.lists(st.one_of(st.binary(max_size=300),
                                  st.sampled_from([*REFUSED, b"< open can0 >", b"< rawmode >", b"<", b">",
                                                             b"< send 181 1 ff >", b"\xff<\x00>"])),
                        max_size=20),
       leave=st.booleans())
def test_arbitrary_bytes_never_kill_the_hub_or_disturb_other_clients(
        shared_hub: tuple[CanHub, can.BusABC, can.BusABC], garbage: list[bytes], leave: bool) -> None:
    hub, a, b = shared_hub
    s = socket.create_connection(("127.0.0.1", hub.port))
    try:
        stop = threading.Event()

        def spray() -> None:
            for chunk in garbage:
                if stop.is_set():
                    return
                try:
                    s.sendall(chunk)
                except OSError:
                    return

        t = threading.Thread(target=spray)
        t.start()
        got = exchange(a, b, can_id=0x190)
        t.join()
        if leave:
            s.close()
        assert got == [bytes([i]) for i in range(5)]
        assert hub.failure is None
    finally:
        s.close()
