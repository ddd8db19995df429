"""The fault runner on the rig's clock (hil/faults/runner.py) acting a serial line's faults
(hil/faults/line.py), recorded to a real MCAP file and read back."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from hil.faults import serial_line
from hil.faults.fault import Fault, parse
from hil.faults.kind import registry
from hil.faults.line import LineFaults
from hil.faults.runner import EVENT_TOPIC, SCHEDULE_TOPIC, FaultRunner
from hil.faults.schedule import Schedule
from hil.recording.writer import Recorder

KINDS = registry(serial_line.kinds(("mti", "laser")))
MSG = bytes(range(256)) * 4


def messages(path: Path) -> list[tuple[str, float, dict]]:
    with open(path, "rb") as f:
        return [(c.topic, m.log_time / 1e9, json.loads(m.data))
                for _, c, m in make_reader(f).iter_messages() if c.topic.startswith("/faults/")]


def test_a_line_s_faults_act_while_they_last_and_are_recorded_when_they_took_effect(tmp_path: Path) -> None:
    lines = {"mti": LineFaults(np.random.default_rng(0)), "laser": LineFaults(np.random.default_rng(1))}
    schedule = Schedule([parse("serial.unplug@1+0.5", KINDS), parse("serial.noise@2+1:target=laser,p=0.5",
                                                                    KINDS)])
    mcap = tmp_path / "run.mcap"
    rec = Recorder(mcap)
    runner = FaultRunner(schedule, lambda f: lines[f.target], rec)
    runner.record_schedule(0.0)
    got: dict[str, list[tuple[float, bytes]]] = {"mti": [], "laser": []}
    origin = 0.25  # the scenario starts a quarter second into the run
    for k in range(400):  # 10 ms steps
        t = k * 0.01
        runner.step(t, origin)
        for name, line in lines.items():
            got[name].append((t, line.to_host(MSG)))
    rec.finish()
    mti = {round(t, 2) for t, d in got["mti"] if d == b""}
    assert min(mti) == 1.25 and max(mti) == 1.74 and len(mti) == 50  # unplugged for 0.5 s, from 1 s
    noisy = [t for t, d in got["laser"] if d != MSG]
    assert round(min(noisy), 2) == 2.25 and round(max(noisy), 2) == 3.24
    assert all(d == MSG for t, d in got["mti"] if not 1.25 <= round(t, 2) < 1.75)
    recorded = messages(mcap)
    topic, _, first = recorded[0]
    assert topic == SCHEDULE_TOPIC and Schedule.from_json(first, KINDS).faults == schedule.faults
    events = [(round(t, 2), d["kind"], d["edge"], d["scheduled"])
              for tp, t, d in recorded if tp == EVENT_TOPIC]
    assert events == [(1.25, "serial.unplug", "start", 1.25), (1.75, "serial.unplug", "end", 1.75),
                      (2.25, "serial.noise", "start", 2.25), (3.25, "serial.noise", "end", 3.25)]


def test_an_unplugged_cable_swallows_what_the_host_sends_too() -> None:
    line = LineFaults(np.random.default_rng(0))
    f = Fault("serial.unplug", "mti", 0.0, 1.0)
    line.start(f)
    assert line.to_device(b"\xfa\xff\x30\x00\xd1") == b"" and line.to_host(MSG) == b""
    line.end(f)
    assert line.to_device(b"\xfa") == b"\xfa" and line.to_host(MSG) == MSG


def test_a_fault_nothing_on_the_rig_can_act_fails_before_the_run() -> None:
    def nobody(f: Fault) -> LineFaults:
        raise KeyError(f"{f.kind}: no {f.target} on this rig")
    with pytest.raises(KeyError, match="no laser"):
        schedule = Schedule([parse("serial.loss@1+1:target=laser", KINDS)])
        FaultRunner(schedule, nobody, Recorder(Path("/dev/null")))
