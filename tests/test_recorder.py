"""MCAP recordings: every record type read back by the mcap readers, python-can's Logger/LogReader and
can.player on .mcap, and a run killed outright recovered."""

from __future__ import annotations

import base64
import json
import os
import signal
import subprocess
import sys
from importlib.metadata import entry_points
from pathlib import Path

import can
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from conftest import ROOT, project_env
from hil.recording.writer import Recorder, recover


def messages(path: Path, topic_prefix: str = ""):
    with path.open("rb") as f:
        return [(ch.topic, ch.message_encoding, m.log_time, m.data)
                for _s, ch, m in make_reader(f).iter_messages(log_time_order=True)
                if ch.topic.startswith(topic_prefix)]


def independent_summary(path: Path) -> dict:
    """The TypeScript MCAP implementation's view of a file (ci/mcap-js, installed by ci/setup.sh)."""
    out = subprocess.run(["node", str(ROOT / "ci" / "mcap-js" / "summary.mjs"), str(path)],
                         capture_output=True, text=True, timeout=60, check=True)
    return json.loads(out.stdout)


def test_every_record_type_reads_back(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    depth = (np.arange(12, dtype=np.uint16).reshape(3, 4) * 700)
    ranges = np.array([1.0, 2.5, np.inf])
    with Recorder(path) as rec:
        rec.serial(0.010, "mti", "device_to_host", b"\xfa\xff\x36\x00\xcb")
        rec.serial(0.011, "mti", "host_to_device", b"\xfa\xff\x30\x00\xd1")
        rec.can(0.020, 0x181, b"\x37\x06", channel="can0", wire_time=75e-6)
        rec.json("/core/outputs", 0.030, {"O_S": 0.1, "O_T": -0.2, "O_D": 0.81, "reason": ""})
        rec.depth(0.033, "/kinect/depth", "kinect", depth)
        rec.laser_scan(0.025, "/laser/scan", "laser", -np.pi / 2, np.pi / 2, ranges)
        rec.transform(0.04, "world", "robot", [1, 2, 0], [0, 0, 0, 1])
        rec.pose(0.05, "/truth/robot", "world", [1, 2, 0], [0, 0, 0, 1])
        rec.metadata("run", {"scenario": "walk", "seed": "7"})
    assert rec.finished
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == 8
        pb_topics = ["/kinect/depth", "/laser/scan", "/tf", "/truth/robot"]
        decoded = {ch.topic: (m.log_time, d) for _s, ch, m, d in reader.iter_decoded_messages(pb_topics)}
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert meta["run"] == {"scenario": "walk", "seed": "7"}
    t, img = decoded["/kinect/depth"]
    assert t == 33_000_000 and (img.width, img.height, img.encoding, img.step) == (4, 3, "16UC1", 8)
    np.testing.assert_array_equal(np.frombuffer(img.data, "<u2").reshape(3, 4), depth)
    _, scan = decoded["/laser/scan"]
    assert list(scan.ranges) == [1.0, 2.5, float("inf")]
    _, tf = decoded["/tf"]
    assert (tf.parent_frame_id, tf.child_frame_id, tf.translation.y) == ("world", "robot", 2.0)
    js = {topic: json.loads(data) for topic, enc, _t, data in messages(path) if enc == "json"}
    assert base64.b64decode(js["/serial/mti/host_to_device"]["data"]) == b"\xfa\xff\x30\x00\xd1"
    assert js["/can/can0"]["arbitration_id"] == 0x181 and js["/can/can0"]["wire_time"] == 75e-6
    assert js["/core/outputs"]["O_D"] == 0.81
    ts = independent_summary(path)
    assert ts["profile"] == "lead-hil"
    assert {t: v["count"] for t, v in ts["topics"].items()} == {
        t: 1 for t in ["/serial/mti/device_to_host", "/serial/mti/host_to_device", "/can/can0",
                       "/core/outputs", "/kinect/depth", "/laser/scan", "/tf", "/truth/robot"]}
    assert ts["topics"]["/kinect/depth"]["schema"] == "foxglove.RawImage"
    assert ts["topics"]["/laser/scan"]["schema"] == "foxglove.LaserScan"
    assert (ts["first_log_time"], ts["last_log_time"]) == ("10000000", "50000000")


def test_bad_direction_is_refused(tmp_path: Path) -> None:
    with Recorder(tmp_path / "x.mcap") as rec, pytest.raises(ValueError, match="direction"):
        rec.serial(0.0, "mti", "sideways", b"")


frames = st.lists(st.tuples(st.integers(0, 0x7FF), st.binary(max_size=8)), min_size=1, max_size=50)


@settings(max_examples=25, deadline=None)
@given(frames)
def test_python_can_logger_and_reader_round_trip(tmp_path_factory, frames) -> None:
    assert ".mcap" in {ep.name for ep in entry_points(group="can.io.message_writer")}
    path = tmp_path_factory.mktemp("can") / "bus.mcap"
    sent = [can.Message(timestamp=100.0 + i * 0.001, arbitration_id=a, data=d, is_extended_id=False,
                        channel="can0") for i, (a, d) in enumerate(frames)]
    with can.Logger(path) as logger:
        for m in sent:
            logger.on_message_received(m)
    got = list(can.LogReader(path))
    assert [(m.arbitration_id, bytes(m.data), m.channel) for m in got] == \
        [(m.arbitration_id, bytes(m.data), "can0") for m in sent]
    assert [round(m.timestamp, 6) for m in got] == [round(m.timestamp, 6) for m in sent]


def test_can_player_replays_a_recording(tmp_path: Path) -> None:
    path = tmp_path / "bus.mcap"
    with Recorder(path) as rec:
        for i in range(5):
            rec.can(i * 0.01, 0x200 + i, bytes([i, 0xAA]))
        rec.serial(0.0, "laser", "device_to_host", b"00P\n")  # not CAN: the player skips it
    out = subprocess.run([sys.executable, "-m", "can.player", "-i", "virtual", "-c", "replay", "-v",
                          "--ignore-timestamps", str(path)], capture_output=True, text=True, timeout=60,
                         env=project_env(), check=True).stdout
    for i in range(5):
        assert f"{0x200 + i:03x}" in out.lower()


KILLED = """
import os, signal, sys
from hil.recording.writer import Recorder
rec = Recorder(sys.argv[1], chunk_size=4096)
for i in range(5000):
    rec.serial(i * 0.001, "encoders", "device_to_host", bytes(range(40)))
os.kill(os.getpid(), signal.SIGKILL)
"""


def test_a_run_killed_outright_is_recovered(tmp_path: Path) -> None:
    damaged, fixed = tmp_path / "killed.mcap", tmp_path / "fixed.mcap"
    proc = subprocess.run([sys.executable, "-c", KILLED, str(damaged)], env=project_env(), timeout=60)
    assert proc.returncode == -signal.SIGKILL
    with damaged.open("rb") as f, pytest.raises(Exception):  # noqa: B017 - no summary: seeking readers fail
        list(make_reader(f).iter_messages())
    saved = recover(damaged, fixed)
    assert saved >= 4900  # at most the last small chunk is lost
    got = messages(fixed)
    assert len(got) == saved
    assert independent_summary(fixed)["topics"]["/serial/encoders/device_to_host"]["count"] == saved
    assert [t for _, _, t, _ in got] == [i * 1_000_000 for i in range(saved)]
    assert os.path.getsize(fixed) > 0
