"""hil.delivery over real ptys, read by a real host process: every write in deadline order, none before
its time, the schedule kept in the median; SCHED_FIFO when permitted, a clean fallback when not; and the
real-time rig's MTi bytes reaching a host never before the wall time of their device time."""

from __future__ import annotations

import base64
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from test_rig import MIXED

from conftest import project_env
from hil import rigfile
from hil.delivery import Delivery
from hil.pty import PtyPort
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


def test_each_write_reaches_the_host_in_deadline_order_never_before_its_time() -> None:
    port = PtyPort()
    try:
        proc = host(port.slave_path)
        delivery = Delivery("test")
        t0 = time.monotonic() + 0.1
        deadlines = [t0 + 0.01 * k for k in range(60)]
        order = [*range(0, 60, 2), *range(1, 60, 2)]  # submitted out of order: evens, then odds
        for k in order:
            delivery.submit(deadlines[k], port.write, b"<%02d>" % k)
        delivery.close()
    finally:
        port.close()  # the host sees the line hang up
    stream, marks = arrivals(proc)
    assert stream == b"".join(b"<%02d>" % k for k in range(60))
    late = np.array([arrival_of(marks, 4 * k) - d for k, d in enumerate(deadlines)])
    assert (late >= 0).all()  # never before its time (CLOCK_MONOTONIC is one clock for all processes)
    assert np.median(late) < 0.005  # and the schedule is kept (in the median: the machine is shared)
    assert len(delivery.lateness) == 60 and min(delivery.lateness) >= 0


def test_a_deadline_already_past_is_written_at_once_and_a_failed_write_is_reported() -> None:
    port = PtyPort()
    delivery = Delivery("test")
    try:
        delivery.submit(time.monotonic() - 1.0, port.write, b"late")
        delivery.flush()
        assert os.read(port._slave, 16) == b"late"
    finally:
        port.close()
    delivery.submit(time.monotonic(), port.write, b"x")  # the port is closed: the write fails
    with pytest.raises(RuntimeError, match="test: a write failed"):
        delivery.flush()
    delivery.close()


def test_the_writer_runs_under_sched_fifo_when_the_process_may() -> None:
    probe = Delivery("probe")
    delivery = Delivery("test")
    delivery.flush()
    probe.close()
    if not delivery.fifo:
        delivery.close()
        pytest.skip("this process may not use SCHED_FIFO")
    assert os.sched_getscheduler(delivery._thread.native_id or 0) == os.SCHED_FIFO
    assert os.sched_getscheduler(0) != os.SCHED_FIFO  # only the writer thread, not the caller
    delivery.close()


REFUSED = """
import os, resource, sys, time
from hil.delivery import Delivery
resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
if os.geteuid() == 0:  # root may always use SCHED_FIFO: become nobody, whose limit is now 0
    os.setgid(65534)
    os.setuid(65534)
r, w = os.pipe()
deliveries = [Delivery("a"), Delivery("b")]
for i, d in enumerate(deliveries):
    d.submit(time.monotonic() + 0.01, lambda data: os.write(w, data), b"%d" % i)
    d.close()
print(os.read(r, 2).decode(), [d.fifo for d in deliveries])
"""


def test_without_permission_it_says_so_once_and_still_writes() -> None:
    done = subprocess.run([sys.executable, "-c", REFUSED], capture_output=True, text=True, timeout=30,
                          env=project_env(), cwd="/")
    assert done.returncode == 0, done.stderr
    assert sorted(done.stdout.split()[0]) == ["0", "1"] and "[False, False]" in done.stdout
    assert done.stderr.count("SCHED_FIFO refused") == 1


def recorded(mcap: Path, topic: str) -> list[tuple[float, bytes]]:
    """(log time, bytes) of each chunk recorded on a serial topic."""
    with mcap.open("rb") as f:
        return [(m.log_time / 1e9, base64.b64decode(json.loads(m.data)["data"]))
                for _s, ch, m in make_reader(f).iter_messages(log_time_order=True) if ch.topic == topic]


@pytest.mark.slow
def test_the_realtime_rig_delivers_each_mti_message_at_its_device_time(tmp_path: Path) -> None:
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
    stream, marks = arrivals(proc)
    chunks = recorded(tmp_path / "rt.mcap", "/serial/mti/device_to_host")
    assert len(chunks) >= 130 and report.bytes_out["mti"] == len(stream)
    assert stream == b"".join(d for _, d in chunks)  # the host got exactly the recorded bytes
    ticks = np.diff([t for t, _ in chunks[-100:]])  # streaming: the recording keeps device time
    assert np.allclose(ticks, 0.01, atol=1e-9)
    late, offset = [], 0
    for t, data in chunks:
        late.append(arrival_of(marks, offset) - (wall0 + t))
        offset += len(data)
    assert min(late) >= 0  # no byte ahead of its device time, though the loop ran 20 ms ahead
    assert np.median(late) < 0.005
