"""Faults on the rig (issue 15): declared in the rig file or given with the command line's, acted by the
emulated devices' lines and the bus on the rig's clock, and recorded."""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path

import pytest
from foxglove_schemas_protobuf.LaserScan_pb2 import LaserScan
from test_rig import by_topic

from core.config import ConfigError
from core.drivers.encoder_board import position_from_pwm
from core.protocols import encoder_board as eb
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


def recorded(tmp: Path, spec: rigfile.RigSpec) -> dict[str, list[tuple[int, bytes]]]:
    """A lockstep run of the rig without the core (the streams started as the drivers would)."""
    mcap = tmp / "run.mcap"
    (tmp / "work").mkdir()
    with Rig(spec, SCENARIO, tmp / "work", mcap) as rig:
        hosts = start_streams(rig.ports())
        rig.run()
        hosts.close()
    return by_topic(mcap)


@pytest.mark.slow
def test_a_pulled_cable_and_lost_syncs_are_acted_and_recorded_when_they_happen(tmp_path: Path) -> None:
    env = rig_file(tmp_path, '[[faults]]\nkind = "serial.unplug"\ntarget = "mti"\n'
                             'start = 1.0\nduration = 0.5\n')
    spec = rigfile.load(env, duration=2.5, core=False, faults=(parse("can.drop@1.2+0.3:id=128", KINDS),))
    topics = recorded(tmp_path, spec)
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


def serial(topics: dict, name: str) -> list[tuple[float, bytes]]:
    return [(t / 1e9, base64.b64decode(json.loads(d)["data"]))
            for t, d in topics[f"/serial/{name}/device_to_host"]]


@pytest.mark.slow
def test_each_device_s_own_faults_show_in_what_its_host_receives(tmp_path: Path) -> None:
    faults = tuple(parse(text, KINDS) for text in (
        "encoders.stuck@1+1:channel=2", "encoders.reset@2.5", "laser.noecho@1+1:from_deg=-10,to_deg=10",
        "stargazer.deadzone@1+0.6", "stargazer.misread@2+0.5:id=99", "kinect.unplug@1+0.5"))
    spec = rigfile.load(duration=3.0, core=False, faults=faults)
    topics = recorded(tmp_path, spec)
    # the encoder board: channel 2's pulse stands still while stuck (the robot drives: it turned before);
    # after the reset the board's clock and sequence start again
    dec = eb.FrameDecoder()
    samples = [(t, eb.decode_sample(f.payload)) for t, data in serial(topics, "encoders")
               for f in dec.feed(data) if f.type == eb.Type.SAMPLE]
    stuck = {position_from_pwm(s.t_on[2], s.t_off[2]) for t, s in samples if 1.05 <= t < 2.0}
    moving = {position_from_pwm(s.t_on[2], s.t_off[2]) for t, s in samples if 0.5 <= t < 1.0}
    assert len(stuck) <= 3 < len(moving)  # one position, +-1 count of the capture's jitter
    seq = [s.seq for t, s in samples]
    i = next(i for i in range(1, len(seq)) if seq[i] < seq[i - 1])
    assert 2.5 <= samples[i][0] < 2.52 and samples[i][1].timestamp_us < samples[i - 1][1].timestamp_us
    # the laser: the host's scans have no echo within +-10 deg while it lasts
    scans = [(t / 1e9, LaserScan.FromString(d)) for t, d in topics["/laser/scan"]]
    ahead = [(t, min(s.ranges[535:546])) for t, s in scans]
    assert all(r == math.inf for t, r in ahead if 1.05 <= t < 2.0)
    assert any(r < 30 for t, r in ahead if t > 2.1)
    # the StarGazer: DeadZone, then every landmark read as 99
    text = [(t, d.decode("ascii")) for t, d in serial(topics, "stargazer")]
    during = [s for t, s in text if 1.15 < t < 1.6]
    assert during and all("~*DeadZone" in s and "~^" not in s for s in during)
    assert any("~^I99|" in s for t, s in text if 2.1 < t < 2.5)
    assert not any("~^I99|" in s for t, s in text if t < 2.0 or t > 2.65)
    # the Kinect: no frame while unplugged
    frames = [t / 1e9 for t, _ in topics["/kinect/depth"]]
    assert not [t for t in frames if 1.0 <= t < 1.5] and [t for t in frames if t > 1.55]
