"""The rig's end of the core's telemetry (hil.coreside.telemetry_sink) fed by the core's own publisher
(core.telemetry) over a real Unix datagram socket: messages recorded at the core's times, garbage
counted, the Kinect frame gate's wait, and the core's first cycle standing in for a lost `cycling`."""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

from mcap.reader import make_reader

from core.telemetry import BODY, CYCLE, EVENT, Telemetry
from hil.coreside.telemetry_sink import TelemetrySink
from hil.recording.writer import Recorder


def _pair(tmp_path: Path) -> tuple[TelemetrySink, Telemetry, Recorder]:
    recorder = Recorder(tmp_path / "rig.mcap")
    sink = TelemetrySink(tmp_path / "telemetry.sock", recorder)
    return sink, Telemetry(str(sink.path), None), recorder


def _settle(sink: TelemetrySink, n: int) -> None:
    deadline = time.monotonic() + 2.0
    while sink.received + sink.malformed < n and time.monotonic() < deadline:
        sink.poll()
        time.sleep(0.001)


def test_messages_are_recorded_at_the_cores_times_and_garbage_is_counted(tmp_path: Path) -> None:
    sink, core, recorder = _pair(tmp_path)
    core.publish(EVENT, 0.5, {"event": "device_ready", "stream": "imu"})
    core.publish(CYCLE, 1.02, {"k": 0})
    raw = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    raw.sendto(b"not json", str(sink.path))
    raw.sendto(b'{"topic": "/core/cycle"}', str(sink.path))  # no time
    _settle(sink, 4)
    assert (sink.received, sink.malformed, sink.cycles) == (2, 2, 1)
    assert sink.event("device_ready") is not None and sink.event("stopped") is None
    sink.close()
    recorder.finish()
    with (tmp_path / "rig.mcap").open("rb") as f:
        got = [(c.topic, m.log_time) for _, c, m in make_reader(f).iter_messages(log_time_order=True)]
    assert got == [("/core/event", 500_000_000), ("/core/cycle", 1_020_000_000)]


def test_the_frame_gate_waits_for_the_frames_body(tmp_path: Path) -> None:
    sink, core, recorder = _pair(tmp_path)
    assert not sink.wait_frame(33_333, 0.05)  # nothing yet: False once the timeout has passed
    later = threading.Timer(0.1, core.publish, (BODY, 1.0, {"frame_us": 66_666, "tracked": True}))
    later.start()
    assert sink.wait_frame(33_333, 60.0)  # a later frame's body answers for an earlier one too
    assert sink.newest_frame_us == 66_666  # True once that body came: not before, not at the timeout
    core.publish(BODY, 1.1, {"frame_us": None})  # not a frame: ignored
    assert not sink.wait_frame(99_999, 0.05) and sink.newest_frame_us == 66_666
    sink.close()
    recorder.finish()


def test_the_first_cycle_stands_in_for_a_lost_cycling_event(tmp_path: Path) -> None:
    sink, core, recorder = _pair(tmp_path)
    core.publish(CYCLE, 2.5, {"k": 3})  # not the first: no stand-in
    _settle(sink, 1)
    assert sink.cycling() is None
    core.publish(CYCLE, 2.44, {"k": 0})
    _settle(sink, 2)
    stand_in = sink.cycling()
    assert stand_in is not None and stand_in["first"] == 2.44
    core.publish(EVENT, 2.44, {"event": "cycling", "first": 2.44, "period": 0.02})
    _settle(sink, 3)
    cycling = sink.cycling()
    assert cycling is not None and cycling["period"] == 0.02  # the event itself, once it is there
    sink.close()
    recorder.finish()
