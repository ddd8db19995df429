"""hil.delivery.process over real ptys and sockets, read by a real host process: every write in deadline
order, none before its time, the schedule kept in the median; what a full pty cannot take counted; a
socket's connection handed over when it is accepted; a failed write reported; the worker under SCHED_FIFO
when permitted, a clean fallback when not; the worker gone when its parent closes it or dies; and the
real-time rig's MTi bytes reaching a host never before the wall time of their device time."""

from __future__ import annotations

import base64
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from test_rig import MIXED

from conftest import project_env
from hil import rigfile
from hil.delivery.process import DeliveryProcess
from hil.ports.pty import PtyPort
from hil.ports.tcp import TcpPort
from hil.ports.unix_socket import UnixSocketServer
from hil.rig import Rig
from hil.scenarios.walk import SCENARIO

# A host: reads a pty until the other side closes it (at most 60 s) and prints every read as
# [time.monotonic(), hex].
HOST = """
import json, os, select, sys, time, tty
fd = os.open(sys.argv[1], os.O_RDWR | os.O_NOCTTY)
tty.setraw(fd)
print("open", flush=True)
reads, end = [], time.monotonic() + 60
while time.monotonic() < end:
    if select.select([fd], [], [], 0.05)[0]:
        try:
            data = os.read(fd, 65536)
        except OSError:  # EIO: the emulator's side is closed
            break
        if not data:
            break
        reads.append([time.monotonic(), data.hex()])
print(json.dumps(reads))
"""


def host(path: str) -> subprocess.Popen[str]:
    proc = subprocess.Popen([sys.executable, "-c", HOST, path], stdout=subprocess.PIPE,
                            text=True, env=project_env())
    assert proc.stdout is not None and proc.stdout.readline() == "open\n"
    return proc


def arrivals(proc: subprocess.Popen[str]) -> tuple[bytes, list[tuple[int, float]]]:
    """Everything the host read, and (offset of each read's first byte, its time)."""
    out, _ = proc.communicate(timeout=60)
    stream, marks = b"", []
    for t, data in json.loads(out):
        marks.append((len(stream), t))
        stream += bytes.fromhex(data)
    return stream, marks


def arrival_of(marks: list[tuple[int, float]], offset: int) -> float:
    """When the read holding byte `offset` came in."""
    return max(t for start, t in marks if start <= offset)


def taken(port: PtyPort, timeout: float = 2.0) -> None:
    """Wait until the host has read what was written: what it has not read when the line hangs up is
    lost (a loaded machine may keep an ordinary host from its read for a while)."""
    end = time.monotonic() + timeout
    time.sleep(0.01)  # the kernel moves written bytes to the slave a moment after the write
    while port.unread() and time.monotonic() < end:
        time.sleep(0.005)


@pytest.fixture(scope="module")
def deadline_writes() -> tuple[bytes, np.ndarray, list[float]]:
    """Sixty writes 10 ms apart, submitted out of order: what the host read, how late each write reached
    it, and the worker's own lateness figures."""
    port = PtyPort()
    try:
        proc = host(port.slave_path)
        delivery = DeliveryProcess("test")
        outlet = port.deliver_by(delivery)
        t0 = time.monotonic() + 0.1
        deadlines = [t0 + 0.01 * k for k in range(60)]
        order = [*range(0, 60, 2), *range(1, 60, 2)]  # submitted out of order: evens, then odds
        for k in order:
            delivery.submit(deadlines[k], outlet, b"<%02d>" % k)
        delivery.close()
        taken(port)
    finally:
        port.close()  # the host sees the line hang up (the worker has let its copy go)
    stream, marks = arrivals(proc)
    late = np.array([arrival_of(marks, 4 * k) - d for k, d in enumerate(deadlines)])
    return stream, late, list(delivery.lateness)


def test_each_write_reaches_the_host_in_deadline_order_never_before_its_time(
        deadline_writes: tuple[bytes, np.ndarray, list[float]]) -> None:
    stream, late, lateness = deadline_writes
    assert stream == b"".join(b"<%02d>" % k for k in range(60))
    assert (late >= 0).all()  # never before its time (CLOCK_MONOTONIC is one clock for all processes)
    assert len(lateness) == 60 and min(lateness) >= 0


@pytest.mark.pace
def test_the_writes_keep_their_schedule(deadline_writes: tuple[bytes, np.ndarray, list[float]]) -> None:
    assert np.median(deadline_writes[1]) < 0.002  # in the median: the machine is shared


def test_a_deadline_already_past_is_written_at_once_and_a_write_to_a_closed_port_is_reported() -> None:
    port = PtyPort()
    with DeliveryProcess("test") as delivery:
        outlet = port.deliver_by(delivery)
        try:
            delivery.submit(time.monotonic() - 1.0, outlet, b"late")
            delivery.flush()
            assert os.read(port._slave, 16) == b"late" and delivery.handed_late == 1
        finally:
            port.close()
        delivery.submit(time.monotonic(), outlet, b"x")  # the port is closed: the write fails
        with pytest.raises(RuntimeError, match=r"test: a write failed \(/dev/pts/\d+: the transport is clo"):
            delivery.flush()
        delivery.submit(time.monotonic(), outlet, b"y")  # reported at once (at the next call), too
        time.sleep(0.1)
        with pytest.raises(RuntimeError, match="test: a write failed"):
            delivery.submit(time.monotonic(), outlet, b"z")


def test_what_a_full_pty_cannot_take_is_lost_and_counted() -> None:
    with PtyPort() as port, DeliveryProcess("test") as delivery:  # no host reads
        outlet = port.deliver_by(delivery)
        for _ in range(64):
            delivery.submit(time.monotonic(), outlet, b"x" * 4096)
        delivery.flush()
        kept = drain(port._slave)
        assert port.tx_dropped > 0 and kept + port.tx_dropped == 64 * 4096


def drain(fd: int) -> int:
    """Bytes readable from `fd` until none come for 0.1 s."""
    os.set_blocking(fd, False)
    n, quiet = 0, time.monotonic() + 0.1
    while time.monotonic() < quiet:
        try:
            n += len(os.read(fd, 65536))
            quiet = time.monotonic() + 0.1
        except BlockingIOError:
            time.sleep(0.005)
    return n


def accept(port: TcpPort | UnixSocketServer, connected: bool = True) -> None:
    """Read until the port has accepted a host (or seen it go)."""
    end = time.monotonic() + 2.0
    while port.connected != connected and time.monotonic() < end:
        port.read()
        time.sleep(0.005)
    assert port.connected == connected


def test_a_tcp_hosts_connection_reaches_the_worker_when_it_is_accepted() -> None:
    with TcpPort("127.0.0.1", 0) as port, DeliveryProcess("test") as delivery:
        outlet = port.deliver_by(delivery)  # before any host: its connection comes later, by SCM_RIGHTS
        delivery.submit(time.monotonic(), outlet, b"lost")
        delivery.flush()
        assert port.tx_dropped == 4
        for session in range(2):  # a host that hangs up and comes back gets its new connection written
            peer = socket.create_connection(port.address, timeout=2)
            accept(port)
            delivery.submit(time.monotonic() + 0.01, outlet, b"session %d" % session)
            delivery.flush()
            assert peer.recv(64) == b"session %d" % session
            peer.close()
            accept(port, connected=False)
        assert port.connections == 2 and port.tx_dropped == 4


def test_a_unix_socket_host_that_takes_nothing_is_let_go_after_the_send_timeout(tmp_path: Path) -> None:
    with UnixSocketServer(tmp_path / "k.sock", send_timeout=0.2) as server, \
            DeliveryProcess("test") as delivery:
        outlet = server.deliver_by(delivery)
        peer = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        peer.connect(str(tmp_path / "k.sock"))
        accept(server)
        for _ in range(40):  # 4 MB: far more than the socket holds; the rest waits in the worker
            delivery.submit(time.monotonic(), outlet, b"F" * 100_000)
        delivery.flush()
        assert server.tx_dropped == 0  # nothing lost yet: the frames wait for the host
        time.sleep(0.4)
        delivery.flush()
        got = drain_socket(peer)  # what the socket held, then the end: the worker hung up
        assert 0 < got < 4_000_000 and got + server.tx_dropped == 4_000_000
        accept(server, connected=False)  # and the rig's read sees it


def drain_socket(peer: socket.socket) -> int:
    peer.settimeout(2.0)
    n = 0
    while data := peer.recv(1 << 20):
        n += len(data)
    return n


def test_the_worker_runs_under_sched_fifo_when_the_process_may() -> None:
    with DeliveryProcess("test") as delivery:
        if not delivery.fifo:
            pytest.skip("this process may not use SCHED_FIFO")
        assert os.sched_getscheduler(delivery.pid or 0) == os.SCHED_FIFO
        assert os.sched_getscheduler(0) != os.SCHED_FIFO  # only the worker, not the caller


REFUSED = """
import os, resource, sys, time
from types import SimpleNamespace
from hil.delivery.process import DeliveryProcess
from hil.delivery.sink import SinkSpec
resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))  # the workers inherit it
# Root may always use SCHED_FIFO, and nobody may not run this venv's python (under /root): as root, ask
# for a priority beyond the highest, which the kernel refuses as well.
priority = os.sched_get_priority_max(os.SCHED_FIFO) + 1 if os.geteuid() == 0 else 10
r, w = os.pipe()
deliveries = [DeliveryProcess("a", priority=priority), DeliveryProcess("b", priority=priority)]
for i, d in enumerate(deliveries):
    d.submit(time.monotonic() + 0.01, d.outlet(SinkSpec("pipe"), w, SimpleNamespace(tx_dropped=0)), b"%d" % i)
    d.close()
print(os.read(r, 2).decode(), [d.fifo for d in deliveries])
"""


def test_without_permission_it_says_so_once_and_still_writes() -> None:
    done = subprocess.run([sys.executable, "-c", REFUSED], capture_output=True, text=True, timeout=30,
                          env=project_env(), cwd="/")
    assert done.returncode == 0, done.stderr
    assert sorted(done.stdout.split()[0]) == ["0", "1"] and "[False, False]" in done.stdout
    assert done.stderr.count("SCHED_FIFO refused") == 1


def gone(pid: int, within: float) -> bool:
    """The process has exited (a zombie counts: its parent, init, may be slow to reap it)."""
    end = time.monotonic() + within
    while time.monotonic() < end:
        try:
            if Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] in "ZX":
                return True
        except FileNotFoundError:
            return True
        time.sleep(0.01)
    return False


def test_the_worker_exits_when_the_rig_closes_it_or_drops_its_end_with_writes_pending() -> None:
    delivery = DeliveryProcess("test")
    assert delivery.proc is not None
    proc = delivery.proc
    delivery.close()
    assert proc.returncode == 0 and delivery.proc is None
    delivery.close()  # twice is harmless
    delivery = DeliveryProcess("test")
    with PtyPort() as port:
        delivery.submit(time.monotonic() + 60, port.deliver_by(delivery), b"never")
        assert delivery.proc is not None
        proc = delivery.proc
        delivery._wire.sock.close()  # EOF without a word: the worker does not wait for its deadline
        assert proc.wait(timeout=2) == 0


PARENT = """
import time
from hil.delivery.process import DeliveryProcess
from hil.ports.pty import PtyPort
port = PtyPort()
delivery = DeliveryProcess("orphan")
delivery.submit(time.monotonic() + 60, port.deliver_by(delivery), b"never")
print(delivery.pid, flush=True)
time.sleep(60)
"""


def test_the_worker_exits_when_its_parent_is_killed() -> None:
    parent = subprocess.Popen([sys.executable, "-c", PARENT], stdout=subprocess.PIPE, text=True,
                              env=project_env())
    try:
        assert parent.stdout is not None
        worker = int(parent.stdout.readline())
        assert not gone(worker, 0.2)
    finally:
        parent.send_signal(signal.SIGKILL)
        parent.wait()
    assert gone(worker, 2.0)


def recorded(mcap: Path, topic: str) -> list[tuple[float, bytes]]:
    """(log time, bytes) of each chunk recorded on a serial topic."""
    with mcap.open("rb") as f:
        return [(m.log_time / 1e9, base64.b64decode(json.loads(m.data)["data"]))
                for _s, ch, m in make_reader(f).iter_messages(log_time_order=True) if ch.topic == topic]


@pytest.fixture(scope="module")
def realtime_mti(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """A real-time run of 2 s (lead 0.03 s) with a host reading the MTi's pty: what the host
    read, the chunks recorded, and how late each chunk's first byte reached the host after the wall time
    of its device time."""
    tmp_path = tmp_path_factory.mktemp("realtime_mti")
    env = tmp_path / "mixed.toml"
    env.write_text(MIXED.format(duration=2.0, out=tmp_path).replace('mode = "realtime"',
                                                                      'mode = "realtime"\nlead = 0.03'))
    spec = rigfile.load(env)
    assert spec.lead == 0.03
    work = tmp_path / "work"
    work.mkdir()
    with Rig(spec, SCENARIO, work, tmp_path / "rt.mcap") as rig:
        proc = host(rig.ports()["mti"])
        report = rig.run()
        wall0 = rig.clock.wall(0.0)  # type: ignore[attr-defined]
        taken(next(link.port for link in rig.links if link.name == "mti"))  # type: ignore[arg-type]
    stream, marks = arrivals(proc)
    chunks = recorded(tmp_path / "rt.mcap", "/serial/mti/device_to_host")
    late, offset = [], 0
    for t, data in chunks:
        late.append(arrival_of(marks, offset) - (wall0 + t))
        offset += len(data)
    return {"stream": stream, "chunks": chunks, "bytes_out": report.bytes_out["mti"], "late": late}


@pytest.mark.slow
def test_the_realtime_rig_delivers_each_mti_message_at_its_device_time(realtime_mti: dict[str, Any]) -> None:
    stream, chunks = realtime_mti["stream"], realtime_mti["chunks"]
    assert len(chunks) >= 130 and realtime_mti["bytes_out"] == len(stream)
    assert stream == b"".join(d for _, d in chunks)  # the host got exactly the recorded bytes
    ticks = np.diff([t for t, _ in chunks[-100:]])  # streaming: the recording keeps device time
    assert np.allclose(ticks, 0.01, atol=1e-9)
    assert min(realtime_mti["late"]) >= 0  # no byte ahead of its device time, though the loop ran 20 ms ahead


@pytest.mark.slow
@pytest.mark.pace
def test_the_realtime_rig_keeps_the_mtis_schedule(realtime_mti: dict[str, Any]) -> None:
    assert np.median(realtime_mti["late"]) < 0.005
