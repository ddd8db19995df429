"""The TCP transport for Ethernet devices: one host at a time, reconnects, losses counted."""

from __future__ import annotations

import socket
import threading
import time

from core.drivers.hokuyo import HokuyoLaser
from core.drivers.serialport import open_port
from firmware_emulators.utm30lx import Utm30lx
from hil.ports.tcp import DEFAULT_PORT, TcpPort
from hil.realtime import run_serial_realtime


def test_bytes_without_a_host_are_counted_and_a_host_gets_what_follows() -> None:
    with TcpPort("127.0.0.1", 0) as port:
        assert port.write(b"lost") == 0 and port.tx_dropped == 4
        host = socket.create_connection(port.address, timeout=2)
        for _ in range(200):  # the listener becomes readable; read() accepts
            port.read()
            if port.connected:
                break
            time.sleep(0.005)
        assert port.connected and port.connections == 1
        host.sendall(b"QT\n")
        got = b""
        for _ in range(200):
            got += port.read()
            if got:
                break
            time.sleep(0.005)
        assert got == b"QT\n"
        assert port.write(b"kept") == 4
        assert host.recv(16) == b"kept"
        host.close()
        for _ in range(200):
            port.read()
            if not port.connected:
                break
            time.sleep(0.005)
        assert not port.connected
    assert DEFAULT_PORT == 10940


def test_a_second_driver_session_after_a_hang_up_finds_the_sensor_streaming_and_stops_it() -> None:
    stop = threading.Event()
    with TcpPort("127.0.0.1", 0) as port:
        runner = threading.Thread(target=run_serial_realtime,
                                  args=(Utm30lx(), port, lambda t: [5.0] * 1081, stop))
        runner.start()
        try:
            host, tcp_port = port.address
            url = f"socket://{host}:{tcp_port}"
            for session in range(2):
                link = open_port(url, 115200, timeout=0.01)
                laser = HokuyoLaser(link)
                laser.start()  # the second time, MD is still running from the first: QT stops it
                scans = []
                while len(scans) < 3:
                    scans += laser.poll()
                assert all(abs(s.ranges - 5.0).max() <= 0.0305 for s in scans), session
                link.close()  # hang up without QT
        finally:
            stop.set()
            runner.join()
    assert port.connections == 2
