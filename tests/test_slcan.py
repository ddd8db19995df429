"""The USB-CAN adapter emulation (slcan on a pty), driven by pyserial and by python-can's slcan client."""

from __future__ import annotations

import time

import can
import serial

from hil.canbus.slcan import SlcanAdapter

BUS = {"interface": "virtual", "channel": "slcan-test"}  # in-process: the adapter and the test share it


def read_reply(port: serial.Serial) -> bytes:
    out = b""
    while not out.endswith((b"\r", b"\a")):
        chunk = port.read(1)
        assert chunk, f"no reply (got {out!r})"
        out += chunk
    return out


def test_commands_replies_and_garbage() -> None:
    with SlcanAdapter(BUS) as adapter, can.Bus(**BUS) as peer:
        host = serial.Serial(adapter.port.slave_path, timeout=2)
        try:
            for command, reply in [(b"V\r", b"V1013\r"), (b"N\r", b"NLH01\r"), (b"S8\r", b"\r"),
                                   (b"t1231AA\r", b"\a"),  # channel still closed
                                   (b"O\r", b"\r"), (b"S6\r", b"\a"),  # no bitrate change while open
                                   (b"t1232AABB\r", b"z\r"), (b"T01ABCDEF0\r", b"Z\r"),
                                   (b"t12\r", b"\a"), (b"t800\r", b"\a"), (b"Q\r", b"\a"),
                                   (b"F\r", b"F00\r")]:
                host.write(command)
                assert read_reply(host) == reply, command
            assert adapter.bitrate == 1_000_000 and adapter.bad_commands == 5
            sent = [peer.recv(1), peer.recv(1)]
            assert [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in sent] == [
                (0x123, False, b"\xaa\xbb"), (0x1ABCDEF, True, b"")]
            host.write(b"x" * 100)  # no CR: garbage, dropped once it is longer than any command
            time.sleep(0.2)
            assert adapter.garbage_bytes == 100
            peer.send(can.Message(arbitration_id=0x7FF, data=b"\x01\x02\x03", is_extended_id=False))
            assert read_reply(host) == b"t7FF3010203\r"
        finally:
            host.close()


def test_python_can_slcan_client() -> None:
    with SlcanAdapter(BUS) as adapter, can.Bus(**BUS) as peer:
        client = can.Bus(interface="slcan", channel=adapter.port.slave_path, bitrate=500_000,
                         sleep_after_open=0)
        try:
            time.sleep(0.1)
            assert adapter.open and adapter.bitrate == 500_000
            client.send(can.Message(arbitration_id=0x601, data=bytes(range(8)), is_extended_id=False))
            m = peer.recv(2)
            assert m is not None and (m.arbitration_id, bytes(m.data)) == (0x601, bytes(range(8)))
            peer.send(can.Message(arbitration_id=0x581, data=b"\x60", is_extended_id=False))
            got = None
            end = time.monotonic() + 2
            while got is None and time.monotonic() < end:
                got = client.recv(0.1)  # replies to commands ("z", CR) read as no frame
            assert got is not None and (got.arbitration_id, bytes(got.data)) == (0x581, b"\x60")
        finally:
            client.shutdown()


def test_a_signed_or_spaced_identifier_is_refused_never_sent_masked() -> None:
    """int(s, 16) takes "-05", " 5" and "0_5": the adapter takes hex digits only."""
    with SlcanAdapter(BUS) as adapter, can.Bus(**BUS) as peer:
        host = serial.Serial(adapter.port.slave_path, timeout=2)
        try:
            host.write(b"O\r")
            assert read_reply(host) == b"\r"
            for command in (b"t-051AA\r", b"t 051AA\r", b"t0_51AA\r", b"T-0000001\r", b"t1231 A\r",
                            b"t1239" + b"00" * 9 + b"\r"):
                host.write(command)
                assert read_reply(host) == b"\a", command
            assert peer.recv(0.2) is None and adapter.bad_commands == 6
        finally:
            host.close()
