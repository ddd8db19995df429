"""Virtual serial ports and the real-time runner, with pyserial on the slave as a host would use it."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest
import serial

from firmware_emulators.serial_device import Emission
from hil.ports.pty import LinkError, PtyPort
from hil.realtime import run_serial_realtime


def test_pty_is_raw_and_binary_clean(tmp_path: Path) -> None:
    every_byte = bytes(range(256)) * 4
    with PtyPort(tmp_path / "ttyEMU") as port:
        assert (tmp_path / "ttyEMU").resolve() == Path(port.slave_path)
        host = serial.Serial(str(tmp_path / "ttyEMU"), 115200, timeout=1)
        try:
            assert port.write(every_byte) == len(every_byte)
            assert host.read(len(every_byte)) == every_byte
            host.write(every_byte)
            host.flush()
            got = b""
            for _ in range(100):
                got += port.read()
                if len(got) >= len(every_byte):
                    break
                threading.Event().wait(0.01)
            assert got == every_byte  # no echo, no CR/LF translation, no flow-control bytes eaten
        finally:
            host.close()
    assert not (tmp_path / "ttyEMU").exists()


class Ticker:
    """A device that sends its tick count every 10 ms of device time and echoes commands upper-cased."""

    baudrate = 115200

    def __init__(self) -> None:
        self.period = 0.01
        self.n = 0
        self.truth: object = None

    def set_truth(self, truth: object) -> None:
        self.truth = truth

    def next_event(self) -> float:
        return self.n * self.period

    def step(self, t: float, rx: bytes) -> list[Emission]:
        out = [Emission(t, rx.upper())] if rx else []
        while self.n * self.period <= t:
            out.append(Emission(self.n * self.period, b"T%05d\n" % self.n))
            self.n += 1
        return out


def test_realtime_runner_emits_samples_in_order_and_answers_commands() -> None:
    stop = threading.Event()
    device = Ticker()
    with PtyPort() as port:
        host = serial.Serial(port.slave_path, 115200, timeout=1)
        runner = threading.Thread(target=run_serial_realtime, args=(device, port, lambda t: t, stop))
        runner.start()
        try:
            ticks = [host.readline() for _ in range(30)]
            host.write(b"hello\n")
            answer = b""
            while b"HELLO" not in answer:
                line = host.readline()
                assert line, "no answer to the command"
                answer += line
        finally:
            stop.set()
            runner.join()
            host.close()
    assert ticks == [b"T%05d\n" % i for i in range(30)]
    assert isinstance(device.truth, float)


def test_a_link_replaces_an_old_symlink_but_never_a_file(tmp_path: Path) -> None:
    old = tmp_path / "tty-old"
    old.symlink_to("/dev/pts/nonexistent")  # a previous run's, left behind
    with PtyPort(old) as port:
        assert os.readlink(old) == port.slave_path
    victim = tmp_path / "notes.txt"
    victim.write_text("keep me\n")
    with pytest.raises(LinkError, match="exists and is not a symlink"):
        PtyPort(victim)
    assert victim.read_text() == "keep me\n"
    with pytest.raises(LinkError, match="No such file or directory"):
        PtyPort(tmp_path / "absent" / "tty")
