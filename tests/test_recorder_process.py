"""The rig's recorder in its own process (hil.recording.process): the file is byte for byte the one an
in-process Recorder writes from the same calls, each as it was when made; a killed rig still leaves a
finished file; a failure in the child is reported, not lost."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from conftest import project_env
from hil.recording.process import BATCH, RecorderError, RecorderProcess
from hil.recording.writer import Recorder, Records


def _calls(rec: Records, n: int) -> None:
    rec.metadata("run", {"scenario": "test"})
    for k in range(n):
        t = 0.01 * k
        rec.serial(t, "mti", "device_to_host", bytes([k % 256]) * 7, written=t + 0.001)
        rec.can(t, 0x181, bytes([k % 256, 1, 2]), wire_time=1e-4)
        rec.json("/truth/state", t, {"k": k, "x": [0.5, float("nan")]})
        if k % 10 == 0:
            rec.depth(t, "/kinect/depth", "kinect", np.full((24, 32), k, np.uint16))
            rec.laser_scan(t, "/laser/scan", "laser", -1.0, 1.0, np.linspace(0.1, 30.0, 181))
            rec.transform(t, "world", "robot", (k, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
            rec.pose(t, "/truth/robot", "world", (k, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))


def test_the_file_is_the_one_a_recorder_in_the_rig_would_write(tmp_path: Path) -> None:
    n = 3 * BATCH + 5  # whole batches and a part batch, sent at finish
    with Recorder(tmp_path / "direct.mcap", chunk_size=4096) as direct:
        _calls(direct, n)
    child = RecorderProcess(tmp_path / "child.mcap", chunk_size=4096)
    _calls(child, n)
    child.finish()
    child.finish()  # twice is harmless
    data = (tmp_path / "child.mcap").read_bytes()
    assert data == (tmp_path / "direct.mcap").read_bytes()
    with (tmp_path / "child.mcap").open("rb") as f:
        topics = [c.topic for _, c, _ in make_reader(f).iter_messages()]
    assert topics.count("/serial/mti/device_to_host") == n and topics.count("/kinect/depth") == 20
    with pytest.raises(RecorderError, match="finished"):
        child.json("/late", 0.0, {})


def test_what_is_recorded_is_what_was_passed(tmp_path: Path) -> None:
    rec = RecorderProcess(tmp_path / "later.mcap")
    depth = np.full((4, 4), 7, np.uint16)
    rec.depth(0.0, "/kinect/depth", "kinect", depth)
    depth[:] = 0  # the caller reuses its buffer before the batch has gone
    rec.finish()
    with (tmp_path / "later.mcap").open("rb") as f:
        (_, _, message), = make_reader(f).iter_messages()
    assert message.data.count(bytes([7, 0])) == 16


RIG = """
import sys, time
from pathlib import Path
from hil.recording.process import RecorderProcess
rec = RecorderProcess(Path(sys.argv[1]))
for k in range(500):
    rec.json("/truth/state", 0.01 * k, {"k": k})
print("recorded", flush=True)
time.sleep(60)
"""


def test_a_killed_rig_leaves_a_finished_file(tmp_path: Path) -> None:
    out = tmp_path / "killed.mcap"
    rig = subprocess.Popen([sys.executable, "-c", RIG, str(out)], stdout=subprocess.PIPE, text=True,
                           env=project_env())
    assert rig.stdout is not None and rig.stdout.readline().strip() == "recorded"
    rig.send_signal(signal.SIGKILL)
    rig.wait()
    deadline = time.monotonic() + 10.0
    summary = None
    while summary is None and time.monotonic() < deadline:  # the child finishes it at end of input
        time.sleep(0.1)
        if not out.exists():  # the child is still starting
            continue
        with out.open("rb") as f:
            try:
                summary = make_reader(f).get_summary()
            except Exception:  # not finished yet: no summary, no footer
                summary = None
    assert summary is not None and summary.statistics is not None
    # every whole batch reached the child; the part batch died with the rig
    assert summary.statistics.message_count == 500 // BATCH * BATCH


def test_a_failure_in_the_child_is_reported(tmp_path: Path) -> None:
    rec = RecorderProcess(tmp_path / "bad.mcap")
    rec.serial(0.0, "mti", "sideways", b"x")  # the Recorder refuses the direction, in the child
    with pytest.raises(RecorderError, match="exit status 1"):
        rec.finish()
