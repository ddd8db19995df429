"""Faults on the rig (issue 15): declared in the rig file or given with the command line's, acted by the
emulated devices' lines and the bus on the rig's clock, and recorded."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from test_rig import by_topic

from core.config import ConfigError
from hil import rigfile
from hil.devices import start_streams
from hil.fault_kinds import KINDS
from hil.faults.fault import parse
from hil.rig import Rig
from hil.scenarios.walk import SCENARIO

RIG = rigfile.DEFAULT_PATH.read_text()


def rig_file(tmp: Path, extra: str) -> Path:
    path = tmp / "rig.toml"
    path.write_text(RIG + extra)
    return path


@pytest.mark.slow
def test_a_pulled_cable_and_lost_syncs_are_acted_and_recorded_when_they_happen(tmp_path: Path) -> None:
    env = rig_file(tmp_path, '[[faults]]\nkind = "serial.unplug"\ntarget = "mti"\n'
                             'start = 1.0\nduration = 0.5\n')
    spec = rigfile.load(env, duration=2.5, core=False, faults=(parse("can.drop@1.2+0.3:id=128", KINDS),))
    mcap = tmp_path / "run.mcap"
    (tmp_path / "work").mkdir()
    with Rig(spec, SCENARIO, tmp_path / "work", mcap) as rig:
        hosts = start_streams(rig.ports())
        rig.run()
        hosts.close()
    topics = by_topic(mcap)
    mti = [t / 1e9 for t, _ in topics["/serial/mti/device_to_host"]]
    assert [t for t in mti if 1.0 <= t < 1.5] == []
    assert any(t < 1.0 for t in mti) and any(t >= 1.5 for t in mti)
    syncs = [t / 1e9 for t, d in topics["/can/can0"] if json.loads(d)["arbitration_id"] == 0x080]
    assert [t for t in syncs if 1.2 < t < 1.5] == [] and len([t for t in syncs if t > 1.5]) >= 40
    schedule = json.loads(topics["/faults/schedule"][0][1])["faults"]
    assert [(f["kind"], f["target"], f["start"], f["duration"]) for f in schedule] == [
        ("serial.unplug", "mti", 1.0, 0.5), ("can.drop", "bus", 1.2, 0.3)]
    events = [(t / 1e9, json.loads(d)) for t, d in topics["/faults/event"]]
    edges = [(round(t, 3), e["kind"], e["edge"]) for t, e in events]
    assert edges == [(1.0, "serial.unplug", "start"), (1.2, "can.drop", "start"),
                     (1.5, "serial.unplug", "end"), (1.5, "can.drop", "end")]


def test_a_fault_on_a_device_the_rig_does_not_emulate_is_refused_before_the_run(tmp_path: Path) -> None:
    env = rig_file(tmp_path, "")
    text = env.read_text().replace('[devices.laser]\nmode = "emulated"\ntransport = "usb"',
                                   '[devices.laser]\nmode = "real"\nport = "/dev/ttyACM0"')
    env.write_text(text)
    noise = parse("serial.noise@0.5+1:target=laser", KINDS)
    spec = rigfile.load(env, duration=1.0, core=False, faults=(noise,))
    (tmp_path / "work").mkdir()
    with pytest.raises(ConfigError, match="nothing on this rig acts on 'laser'"):
        Rig(spec, SCENARIO, tmp_path / "work", tmp_path / "run.mcap")


def test_a_rig_file_s_bad_fault_names_its_key(tmp_path: Path) -> None:
    env = rig_file(tmp_path, '\n[[faults]]\nkind = "serial.unplug"\nstart = 1.0\n')
    with pytest.raises(ConfigError, match=r"faults\[0\]\.duration: serial.unplug lasts"):
        rigfile.load(env)
