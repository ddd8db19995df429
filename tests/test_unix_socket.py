"""hil.ports.unix_socket: the harness end of the Kinect's socket, polled every harness step."""

from __future__ import annotations

import socket
import time
from pathlib import Path

from hil.ports.unix_socket import UnixSocketServer


def host(path: Path) -> socket.socket:
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.connect(str(path))
    return s


def read_until(server: UnixSocketServer, n: int, timeout: float = 2.0) -> bytes:
    got, end = b"", time.monotonic() + timeout
    while len(got) < n and time.monotonic() < end:
        got += server.read()
    return got


def test_a_host_is_accepted_its_bytes_read_and_a_new_host_replaces_it(tmp_path: Path) -> None:
    with UnixSocketServer(tmp_path / "k.sock") as server:
        assert server.read() == b"" and not server.connected
        assert server.write(b"lost") == 0 and server.tx_dropped == 4
        first = host(tmp_path / "k.sock")
        first.sendall(b"mode")  # sent before the harness's first read: that read returns it
        assert server.read() == b"mode" and server.connected and server.connections == 1
        assert server.read() == b""  # nothing more: no block, still connected
        assert server.connected
        assert server.write(b"frame") == 5 and first.recv(16) == b"frame"
        second = host(tmp_path / "k.sock")
        second.sendall(b"again")
        assert read_until(server, 5) == b"again" and server.connections == 2
        assert first.recv(16) == b""  # the first host was let go
        second.close()
        end = time.monotonic() + 2.0
        while server.connected and time.monotonic() < end:
            assert server.read() == b""
        assert not server.connected  # the host went away: seen by a read
        third = host(tmp_path / "k.sock")
        assert server.write(b"x") == 1 and third.recv(1) == b"x"  # write() accepts a waiting host too
        third.close()
