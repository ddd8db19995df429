"""The UTM-30LX driver against the emulator in another process, over a pty (USB) and TCP (-EW), and
the independent hokuyolx client against the emulator over TCP."""

from __future__ import annotations

import json
import math
import random
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from conftest import lead_hil, project_env
from core.drivers.hokuyo import HokuyoLaser, LaserConfig, LaserScan
from core.drivers.serialport import open_port
from core.protocols import scip2
from core.protocols.scip2 import Measure
from firmware_emulators.serial_device import Emission
from firmware_emulators.utm30lx import Utm30lx
from hil.ports.pty import PtyPort
from hil.realtime import run_serial_realtime
from hil.scene2d import paper_arena

POSE = (1.0, 1.5, math.pi / 2)  # the bench runner's default pose


@pytest.fixture
def emulator(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """`lead-hil emulate laser` in its own process; yields the URL a host opens."""
    tcp = request.param == "tcp"
    args = ["--tcp", "127.0.0.1:0"] if tcp else ["--link", str(tmp_path / "ttyLASER")]
    proc = subprocess.Popen(lead_hil("emulate", "laser", *args), stdout=subprocess.PIPE, text=True,
                            env=project_env())
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert "UTM-30LX emulator on" in line, line
        yield "socket://" + line.split("tcp ")[1].strip() if tcp else str(tmp_path / "ttyLASER")
    finally:
        proc.terminate()
        assert proc.wait(10) == 0


def collect(laser: HokuyoLaser, n: int) -> list[LaserScan]:
    scans: list[LaserScan] = []
    for _ in range(2000):
        scans += laser.poll()
        if len(scans) >= n:
            return scans
    raise AssertionError(f"only {len(scans)} scans")


@pytest.mark.parametrize("emulator", ["pty", "tcp"], indirect=True)
def test_driver_streams_the_window_at_25_ms_in_sensor_time(emulator: str, tmp_path: Path) -> None:
    cfg = tmp_path / "laser.toml"
    cfg.write_text(f'port = "{emulator}"\n')
    laser = HokuyoLaser.from_config(LaserConfig.load(cfg))
    try:
        m = laser.start()
        assert (m.start, m.end) == (180, 900)  # -90..+90 deg of robot.toml, 0.25 deg steps
        scans = collect(laser, 12)
        laser.stop()
    finally:
        laser.link.close()
    assert np.allclose(np.diff([s.t for s in scans]), 0.025, atol=1e-9)
    assert laser.stats.missed_scans == 0 and laser.decoder.stats.dropped_bytes == 0
    s = scans[-1]
    assert s.angles[0] == pytest.approx(-math.pi / 2) and s.angles[-1] == pytest.approx(math.pi / 2)
    truth = paper_arena().ranges(*POSE, s.angles)
    assert np.all(np.abs(s.ranges - truth) <= 0.0305)


HOKUYOLX_CLIENT = """
import json, sys
import numpy as np
from hokuyolx import HokuyoLX
lx = HokuyoLX(addr=(sys.argv[1], int(sys.argv[2])), timeout=5)  # time sync, PP, BM, as it does by default
_, scan = lx.get_dist()
# Every tenth scan: hokuyolx expects each recv() to end where a message ends, and on a loaded machine
# it can fall 25 ms behind. (For the same reason the first scan may be swallowed with MD's echo.)
stamps = [int(ts) for _, ts, _ in lx.iter_dist(scans=4, start=180, end=900, skips=9)]
print(json.dumps({"info": [lx.model, lx.dmin, lx.dmax, lx.amin, lx.amax, lx.aforw, lx.scan_freq],
                  "prot": lx.version()["PROT"], "scan": scan.tolist(), "angles": lx.get_angles().tolist(),
                  "stamps": stamps, "state": lx.laser_state()[0]}))
lx.close()
"""


@pytest.mark.parametrize("emulator", ["tcp"], indirect=True)
def test_hokuyolx_reads_the_emulator_over_tcp(emulator: str) -> None:
    # In its own process, with a timeout: hokuyolx spins forever on a connection closed under it.
    host, port = emulator.removeprefix("socket://").split(":")
    done = subprocess.run([sys.executable, "-c", HOKUYOLX_CLIENT, host, port], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)
    assert got["info"] == ["UTM-30LX", 23, 60000, 0, 1080, 540, 40] and got["prot"] == "SCIP 2.0"
    truth = paper_arena().ranges(*POSE, np.array(got["angles"]))
    assert np.all(np.abs(np.array(got["scan"]) / 1000.0 - truth) <= 0.0305)
    assert len(got["stamps"]) >= 3 and set(np.diff(got["stamps"]).tolist()) == {250}
    assert got["state"] == 0  # a finite MD turns the laser off when done


class Garbling:
    """The laser with a noisy line: what it sends is damaged on the way to the pty. (Around the device,
    not the transport: in real time a delivery worker process writes to the pty, not this one.)"""

    def __init__(self, device: Utm30lx, seed: int) -> None:
        self.device = device
        self.rng = random.Random(seed)
        self.damaged = 0

    def next_event(self) -> float | None:
        return self.device.next_event()

    def set_truth(self, truth: np.ndarray) -> None:
        self.device.set_truth(truth)

    def step(self, t: float, rx: bytes) -> list[Emission]:
        return [Emission(e.t, self.garble(e.data)) for e in self.device.step(t, rx)]

    def garble(self, data: bytes) -> bytes:
        if len(data) > 1000 and self.rng.random() < 0.3:  # scans only: commands' replies get through
            b = bytearray(data)
            where = self.rng.randrange(len(b))
            b[where:where] = bytes(self.rng.randrange(256) for _ in range(self.rng.randrange(1, 40)))
            data = bytes(b)
            self.damaged += 1
        return data


def test_driver_survives_a_damaged_line_and_counts_it() -> None:
    device = Utm30lx()
    angles = (np.arange(1081) - 540) * (2 * math.pi / 1440)
    truth = paper_arena().ranges(*POSE, angles)
    stop = threading.Event()
    with PtyPort() as pty:
        line = Garbling(device, seed=7)
        runner = threading.Thread(target=run_serial_realtime, args=(line, pty, lambda t: truth, stop))
        runner.start()
        link = open_port(pty.slave_path, 115200, timeout=0.01)
        try:
            laser = HokuyoLaser(link)
            laser.start()
            scans = collect(laser, 30)
        finally:
            stop.set()
            runner.join()
            link.close()
    s = laser.decoder.stats
    assert line.damaged > 0
    assert s.bad_checksum + s.malformed > 0 and s.dropped_bytes > 0
    lost = laser.stats.missed_scans
    assert lost > 0 and len(scans) + lost == round((scans[-1].t - scans[0].t) / 0.025) + 1
    for scan in scans:  # what got through is whole and right
        assert np.all(np.abs(scan.ranges - paper_arena().ranges(*POSE, scan.angles)) <= 0.0305)


def test_driver_names_a_silent_or_refusing_sensor() -> None:
    from core.drivers.hokuyo import LaserError

    with PtyPort() as pty:
        link = open_port(pty.slave_path, 115200, timeout=0.005)
        try:
            laser = HokuyoLaser(link, reply_reads=5)
            with pytest.raises(LaserError, match="QT: no reply after 5 reads"):
                laser.start()
        finally:
            link.close()


def test_a_vanished_port_is_a_laser_error_not_a_traceback() -> None:
    from core.drivers.hokuyo import LaserError

    pty = PtyPort()
    link = open_port(pty.slave_path, 115200, timeout=0.005)
    laser = HokuyoLaser(link)
    link.close()  # as when the USB cable is pulled
    pty.close()
    with pytest.raises(LaserError, match="reading the laser's port failed"):
        laser.poll()


def test_a_sensor_reporting_impossible_parameters_is_refused_by_name() -> None:
    from core.drivers.hokuyo import LaserError
    from firmware_emulators.utm30lx import Utm30lxSpec

    stop = threading.Event()
    device = Utm30lx(Utm30lxSpec(afrt=2000))  # front step outside AMIN..AMAX
    with PtyPort() as pty:
        truth = np.full(1081, 9.0)
        runner = threading.Thread(target=run_serial_realtime, args=(device, pty, lambda t: truth, stop))
        runner.start()
        link = open_port(pty.slave_path, 115200, timeout=0.01)
        try:
            with pytest.raises(LaserError, match=r"PP parameters make no sense: .*'AFRT': '2000'"):
                HokuyoLaser(link).start()
        finally:
            stop.set()
            runner.join()
            link.close()


UTM_PP = {"DMIN": 23, "DMAX": 60000, "ARES": 1440, "AMIN": 0, "AMAX": 1080, "AFRT": 540, "SCAN": 2400}


def streamed(stamps: list[int], after: bytes = b"") -> tuple[list[LaserScan], HokuyoLaser]:
    """What the driver makes of MD scans with these timer stamps (the last one followed by `after` in
    the same write), each read on its own: the pty drops what does not fit its buffer."""
    measure = Measure("MD", 0, 1080, 1, 0, 0)
    wire = [scip2.encode_scan(measure.command_line().echo, "99", s, np.full(1081, 1000), 3) for s in stamps]
    wire[-1] += after
    with PtyPort() as pty:
        link = open_port(pty.slave_path, 115200, timeout=0.01)
        try:
            laser = HokuyoLaser(link)
            laser.params, laser.measure = dict(UTM_PP), measure  # as start() leaves them
            scans: list[LaserScan] = []
            for chunk in wire:
                assert pty.write(chunk) == len(chunk)
                for _ in range(5):
                    scans += laser.poll()
        finally:
            link.close()
    return scans, laser


def test_nonsense_after_a_good_scan_in_the_same_read_loses_nothing() -> None:
    scans, laser = streamed([1000], b"GD0540054001\n00P\n\x7f\x7f\x7f\x7fl\n0m0=\n\nPP\n\xb00P\n\n")
    assert [s.timestamp_ms for s in scans] == [1000] and laser.decoder.stats.malformed == 1


def test_one_early_stamp_is_dropped_not_taken_for_a_wrap() -> None:
    scans, laser = streamed([1000, 1025, 1050, 1050 - 1050, 1075, 1100])
    assert [s.t for s in scans] == [1.0, 1.025, 1.05, 1.075, 1.1]
    assert (laser.stats.time_jumps, laser.stats.missed_scans) == (1, 0)


def test_a_timer_reset_keeps_the_time_line_going() -> None:
    scans, laser = streamed([5000, 5025, 0, 25, 50])
    # the first stamp after the reset is dropped (unconfirmed); it counts as one period after 5025
    assert [s.t for s in scans] == [5.0, 5.025, 5.075, 5.1]
    assert (laser.stats.time_jumps, laser.stats.missed_scans) == (1, 0)


def test_the_24_bit_timer_wraps_and_lost_scans_are_counted() -> None:
    top = (1 << 24) - 30
    scans, laser = streamed([top, top + 25, 20, 95])  # 20: past the wrap; 95: two scans lost
    assert [s.t for s in scans] == [top / 1000, (top + 25) / 1000, ((1 << 24) + 20) / 1000,
                                    ((1 << 24) + 95) / 1000]
    assert (laser.stats.time_jumps, laser.stats.missed_scans) == (0, 2)


@pytest.mark.parametrize("emulator", ["pty"], indirect=True)
def test_the_emulator_process_answers_unicode_digits_with_a_status(emulator: str) -> None:
    link = open_port(emulator, 115200, timeout=0.05)
    try:
        link.write(b"MD0\xb900108001000\nQT\n")
        want = scip2.encode_reply(b"MD0\xb900108001000", "01") + scip2.encode_reply(b"QT", "00")
        got = b""
        for _ in range(100):
            got += link.read(4096)
            if len(got) >= len(want):
                break
    finally:
        link.close()
    assert got == want  # and the process is still there to answer QT
