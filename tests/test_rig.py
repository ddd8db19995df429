"""The rig assembled from real components: the pybullet world, every emulator on its pty/socket, the CAN
hub with the two drive emulators, the MCAP recorder, in lockstep and in real time."""

from __future__ import annotations

import gc
import hashlib
import json
import re
import signal
import socket
import subprocess
import sys
import threading
import time
import tomllib
from collections import defaultdict
from pathlib import Path

import can
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from conftest import ROOT, lead_hil, project_env
from core.config import ConfigError
from hil import rigfile
from hil.core_config import core_config, to_toml
from hil.coreside.cycle_wait import CycleWait
from hil.devices import start_streams
from hil.devices.drives import DriveBus
from hil.devices.laser import MD as LASER_MD
from hil.rig import Rig
from hil.scenarios.walk import SCENARIO

RATES = {"/serial/mti/device_to_host": 100.0, "/serial/encoders/device_to_host": 250.0,
         "/serial/laser/device_to_host": 40.0, "/serial/stargazer/device_to_host": 10.0,
         "/kinect/depth": 30.0, "/laser/scan": 40.0}
DURATION = 2.5


def lockstep_run(tmp: Path, name: str, seed: int, duration: float = DURATION) -> Path:
    spec = rigfile.load(seed=seed, duration=duration, core=False)
    mcap = tmp / f"{name}.mcap"
    work = tmp / name
    work.mkdir()
    with Rig(spec, SCENARIO, work, mcap) as rig:
        hosts = start_streams(rig.ports())
        rig.run()
        hosts.close()
    return mcap


def by_topic(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    out: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    with path.open("rb") as f:
        for _s, ch, m in make_reader(f).iter_messages(log_time_order=True):
            out[ch.topic].append((m.log_time, m.data))
    return out


def digests(topics: dict[str, list[tuple[int, bytes]]], before: float = 1e9) -> dict[str, str]:
    """Per device topic: sha256 over (log time, record) of everything before `before` s."""
    out = {}
    for topic, msgs in topics.items():
        if topic.startswith(("/serial/", "/can/", "/kinect/")):
            h = hashlib.sha256()
            for t, data in msgs:
                if t < before * 1e9:
                    h.update(t.to_bytes(8, "little") + data)
            out[topic] = h.hexdigest()
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("rig")
    return {"a": lockstep_run(tmp, "a", 3), "b": lockstep_run(tmp, "b", 3),
            "other": lockstep_run(tmp, "other", 4, 1.0)}


@pytest.mark.slow
def test_every_device_is_recorded_at_its_rate_in_sample_time(runs: dict[str, Path]) -> None:
    topics = by_topic(runs["a"])
    for topic, rate in RATES.items():
        t = np.array([lt for lt, _ in topics[topic]]) / 1e9
        late = t[t >= 1.0]  # every stream is running by 1 s (the MTi wakes up at 0.6 s)
        assert np.median(np.diff(late)) == pytest.approx(1 / rate, rel=1e-3), topic
        assert abs(len(late) - (DURATION - 1.0) * rate) <= 1, topic
    # the host's commands are recorded too, and the CAN bus carries the scripted master's cycle at 50 Hz
    assert json.loads(topics["/serial/laser/host_to_device"][0][1])["port"] == "laser"
    syncs = [t for t, d in topics["/can/can0"] if json.loads(d)["arbitration_id"] == 0x080]
    assert np.median(np.diff(syncs)) == pytest.approx(0.02e9, rel=1e-6)
    assert {"/tf", "/truth/robot", "/truth/state", "/truth/laser", "/faults/schedule"} <= topics.keys()
    # the robot moved: the drives turned the wheels from the scripted command over CAN
    last = json.loads(topics["/truth/state"][-1][1])
    assert last["robot"]["y"] > 1.5 + 0.2 and last["wheels"]["left"]["speed"] > 1.0


@pytest.mark.slow
def test_the_recording_reads_back_in_the_typescript_reader(runs: dict[str, Path]) -> None:
    topics = by_topic(runs["a"])
    out = subprocess.run(["node", str(ROOT / "ci" / "mcap-js" / "summary.mjs"), str(runs["a"])],
                         capture_output=True, text=True, timeout=60, check=True)
    ts = json.loads(out.stdout)
    assert {t: v["count"] for t, v in ts["topics"].items()} == {t: len(m) for t, m in topics.items()}
    assert ts["topics"]["/kinect/depth"]["schema"] == "foxglove.RawImage"
    assert ts["topics"]["/tf"]["schema"] == "foxglove.FrameTransform"


@pytest.mark.slow
def test_the_same_seed_gives_bit_identical_device_bytes(runs: dict[str, Path]) -> None:
    a, b, other = (digests(by_topic(runs[k]), before=1.0) for k in ("a", "b", "other"))
    assert a == b
    assert len(a) >= 7  # five devices' output, the hosts' commands, the CAN bus
    assert a["/serial/mti/device_to_host"] != other["/serial/mti/device_to_host"]  # the seed matters
    assert digests(by_topic(runs["a"])) == digests(by_topic(runs["b"]))  # and over the whole run


MIXED = """
[world]
duration = {duration}
[clock]
mode = "realtime"
[recorder]
out = "{out}"
[devices.mti]
mode = "emulated"
[devices.encoders]
mode = "real"
port = "/dev/ttyUSB1"
[devices.laser]
mode = "real"
port = "socket://192.168.0.10:10940"
[devices.stargazer]
mode = "real"
port = "/dev/ttyUSB0"
[devices.kinect]
mode = "real"
uri = "freenect://0"
[devices.drives]
mode = "real"
[devices.drives.can]
interface = "slcan"
channel = "/dev/ttyACM0"
bitrate = 1000000
"""

MTI_HOST = """
import json, sys, time
from core.drivers.mti import MtiDriver
drv = MtiDriver.open(sys.argv[1])
info = drv.configure()
samples = []
end = time.monotonic() + float(sys.argv[2])
while time.monotonic() < end:
    samples += drv.read()
print(json.dumps({"rate": info.rate_hz, "n": len(samples), "gaps": drv.stats.gaps,
                  "bad": drv.decoder.stats.bad_checksum, "malformed": drv.stats.malformed,
                  "dt": [b.t - a.t for a, b in zip(samples, samples[1:])],
                  "g": [sum(v * v for v in s.acc) ** 0.5 for s in samples]}))
"""


@pytest.mark.slow
def test_a_host_process_reads_a_correct_stream_from_a_mixed_rig(tmp_path: Path) -> None:
    env = tmp_path / "mixed.toml"
    env.write_text(MIXED.format(duration=4.0, out=tmp_path))
    spec = rigfile.load(env)
    assert [n for n, d in spec.devices.items() if d.emulated] == ["mti"]
    work = tmp_path / "work"
    work.mkdir()
    with Rig(spec, SCENARIO, work, tmp_path / "mixed.mcap") as rig:
        assert rig.ports().keys() == {"mti"} and rig.hub is None  # real devices: not emulated, not fed
        cfg = core_config(rig)
        assert cfg["laser"]["port"] == "socket://192.168.0.10:10940"
        assert cfg["drives"]["can"]["interface"] == "slcan"
        host = subprocess.Popen([sys.executable, "-c", MTI_HOST, rig.ports()["mti"], "2.0"],
                                stdout=subprocess.PIPE, text=True, env=project_env())
        rig.run()
        out, _ = host.communicate(timeout=30)
    got = json.loads(out)
    assert got["rate"] == pytest.approx(100.0) and got["n"] >= 150
    assert got["gaps"] == got["bad"] == got["malformed"] == 0
    assert np.allclose(got["dt"], 0.01, atol=1e-6)  # device time: every sample, none lost
    assert np.median(got["g"]) == pytest.approx(9.81, abs=0.5)  # the handle feels gravity


@pytest.mark.parametrize(("table", "values", "key"), [
    ("world", {"floor": "ice"}, "world.floor"),
    ("world", {"seeed": 1}, "world.seeed"),
    ("devices.mti", {"mode": "emulated", "model": "mti-9"}, "devices.mti.model"),
    ("devices.kinect", {"mode": "emulated", "resolution": "1280x1024"}, "devices.kinect.resolution"),
    ("devices.laser", {"mode": "real"}, "devices.laser.port"),
    ("devices.laser", {"mode": "emulated", "transport": "wifi"}, "devices.laser.transport"),
    ("devices.drives", {"mode": "real", "can": 3}, "devices.drives.can"),
    ("devices.drives", {"mode": "real", "can": {"channel": "can0"}}, "devices.drives.can.interface"),
    ("devices.sonar", {"mode": "real"}, "devices.sonar"),
    ("clock", {"mode": "fast"}, "clock.mode"),
    ("clock", {"mode": "realtime", "lead": -0.005}, "clock.lead"),
    ("recorder", {"chunk_size": 10}, "recorder.chunk_size"),
])
def test_rig_file_errors_name_the_file_and_the_key(tmp_path: Path, table: str, values: dict,
                                                   key: str) -> None:
    data = tomllib.loads(rigfile.DEFAULT_PATH.read_text())
    *parents, name = table.split(".")
    node = data
    for p in parents:
        node = node[p]
    node[name] = values  # replaces the default's table
    path = tmp_path / "bad.toml"
    path.write_text(to_toml(data))
    with pytest.raises(ConfigError) as err:
        rigfile.load(path)
    assert err.value.file == str(path) and err.value.key == key


def test_a_missing_device_is_named(tmp_path: Path) -> None:
    path = tmp_path / "rig.toml"
    text = re.sub(r"\[devices\.kinect\]\n[^[]*", "", rigfile.DEFAULT_PATH.read_text())  # the whole table
    path.write_text(text)
    with pytest.raises(ConfigError, match=r"devices\.kinect: missing"):
        rigfile.load(path)


@pytest.mark.slow
def test_lead_hil_run_walk_writes_the_recording(tmp_path: Path) -> None:
    # the rig alone (the scripted master drives); tests/test_lockstep_core.py runs it with the core
    argv = lead_hil("run", "walk", "--no-core", "--seed", "2", "--duration", "1", "--out", str(tmp_path))
    done = subprocess.run(argv, capture_output=True, text=True, timeout=120, env=project_env())
    assert done.returncode == 0, done.stderr
    mcap = tmp_path / "walk-seed2.mcap"
    assert f"wrote {mcap}" in done.stdout
    topics = by_topic(mcap)
    assert len(topics["/serial/encoders/device_to_host"]) == 250 and topics["/can/can0"]


def test_lead_hil_run_refuses_a_bad_rig_file(tmp_path: Path) -> None:
    bad = tmp_path / "rig.toml"
    bad.write_text(rigfile.DEFAULT_PATH.read_text().replace('floor = "flat"', "floor = 3"))
    done = subprocess.run(lead_hil("run", "walk", "--env", str(bad)), capture_output=True, text=True,
                          timeout=60, env=project_env())
    assert done.returncode == 2 and f"{bad}: world.floor: expected a string" in done.stderr
    assert "Traceback" not in done.stderr


def test_the_core_wait_reports_cycles_nobody_answered(tmp_path: Path) -> None:
    env = tmp_path / "wait.toml"
    env.write_text(rigfile.DEFAULT_PATH.read_text().replace("wait_for_core = false", "wait_for_core = true")
                   .replace("core_timeout = 2.0", "core_timeout = 0.01"))
    spec = rigfile.load(env, duration=0.115, core=False)
    work = tmp_path / "work"
    work.mkdir()
    with Rig(spec, SCENARIO, work, tmp_path / "wait.mcap") as rig:
        # the core is the master: the rig sends no commands of its own
        assert isinstance(rig.bus, DriveBus) and rig.bus.master is None
        report = rig.run()
    # boundaries T_k + cycle_lag (0.04 s) up to 0.115 s: k = 1, 2, 3; the run ends at the last one
    assert report.cycles_waited == 3 and report.core_timeouts == [1, 2, 3]
    assert report.duration == pytest.approx(0.1, abs=1e-9)  # the world's last step: nothing after it
    assert json.loads(by_topic(tmp_path / "wait.mcap")["/rig/core_wait"][0][1])["timeouts"] == [1, 2, 3]



def test_a_realtime_run_freezes_the_heap_and_close_thaws_it(tmp_path: Path) -> None:
    # a full collection of the rig's heap took 35-64 ms and made the loop fall behind (docs/rig.md)
    assert gc.get_freeze_count() == 0
    spec = rigfile.load(duration=0.2, realtime=True, core=False)
    with Rig(spec, SCENARIO, tmp_path, tmp_path / "rt.mcap") as rig:
        report = rig.run()
        frozen = gc.get_freeze_count()
    assert frozen > 10_000 and gc.get_freeze_count() == 0
    assert report.duration >= 0.2 and report.bytes_out["mti"] > 0


def test_the_lockstep_rig_stops_at_each_cycle_until_the_core_answers(tmp_path: Path) -> None:
    env = tmp_path / "wait.toml"
    env.write_text(rigfile.DEFAULT_PATH.read_text().replace("wait_for_core = false", "wait_for_core = true"))
    spec = rigfile.load(env, duration=0.2, core=False)
    work = tmp_path / "work"
    work.mkdir()
    cycles = round((0.2 - spec.cycle_lag) * 50)  # the boundaries T_k + cycle_lag up to 0.2 s
    with Rig(spec, SCENARIO, work, tmp_path / "wait.mcap") as rig:
        done = threading.Event()

        def core() -> None:
            """A master on its own connection that answers cycle k once the rig's time has reached T_k
            (as the core does once its inputs are complete) and then takes its time over it."""
            with can.Bus(**rig.can_options()) as bus:
                for k in range(1, cycles + 1):
                    while rig.clock.now() < k * 0.02 - 1e-9:
                        time.sleep(0.001)
                    time.sleep(0.01)  # the rig must not move on meanwhile
                    for cob in (0x201, 0x202, 0x080):
                        bus.send(can.Message(arbitration_id=cob, data=b"" if cob == 0x080 else bytes(6),
                                             is_extended_id=False))
            done.set()

        threading.Thread(target=core, daemon=True).start()
        report = rig.run()
        assert done.wait(10)
    assert report.cycles_waited == cycles and report.core_timeouts == []
    frames = [json.loads(d) | {"t": t / 1e9} for t, d in by_topic(tmp_path / "wait.mcap")["/can/can0"]]
    syncs = [f["t"] - f["wire_time"] for f in frames if f["arbitration_id"] == 0x080]
    # each cycle's frames went on the wire while time stood at its boundary T_k + cycle_lag, T_k = k / 50 s
    # (the SYNC after the two RPDOs, so it starts their wire times later)
    boundaries = np.arange(1, cycles + 1) * 0.02 + spec.cycle_lag
    assert np.allclose(np.array(syncs) - boundaries, syncs[0] - boundaries[0], atol=1e-9)
    assert 0 < syncs[0] - boundaries[0] < 0.001


def test_the_laser_s_ethernet_variant_serves_scip_on_tcp(tmp_path: Path) -> None:
    data = tomllib.loads(rigfile.DEFAULT_PATH.read_text())
    data["devices"]["laser"]["transport"] = "ethernet"
    env = tmp_path / "eth.toml"
    env.write_text(to_toml(data))
    spec = rigfile.load(env, duration=0.3, core=False)
    work = tmp_path / "work"
    work.mkdir()
    with Rig(spec, SCENARIO, work, tmp_path / "eth.mcap") as rig:
        url = rig.ports()["laser"]
        assert url.startswith("socket://127.0.0.1:")
        host, port = url.removeprefix("socket://").split(":")
        with socket.create_connection((host, int(port))) as s:
            s.sendall(LASER_MD)  # waits in the kernel: the rig's first step accepts and reads it
            rig.run()
            s.settimeout(5)
            got = b""
            while got.count(b"\n\n") < 1 + 10:  # the echo, then 0.3 s of scans at 40 Hz (the 1st at 25 ms)
                got += s.recv(65536)
    assert got.startswith(LASER_MD[:-1] + b"\n00P\n")


def test_a_real_shared_bus_is_recorded_and_an_adapter_is_left_to_the_core(tmp_path: Path) -> None:
    data = tomllib.loads(rigfile.DEFAULT_PATH.read_text())
    data["devices"]["drives"] = {"mode": "real", "record": True,
                                 "can": {"interface": "virtual", "channel": f"rig-{tmp_path.name}"}}
    env = tmp_path / "bus.toml"
    env.write_text(to_toml(data))
    spec = rigfile.load(env, duration=0.05, core=False)
    work = tmp_path / "work"
    work.mkdir()
    with Rig(spec, SCENARIO, work, tmp_path / "bus.mcap") as rig, \
            can.Bus(interface="virtual", channel=f"rig-{tmp_path.name}") as drive:
        assert rig.hub is None and rig.listener is not None
        for i in range(3):  # a real drive's boot-up messages
            drive.send(can.Message(arbitration_id=0x701 + i, data=b"\x00", is_extended_id=False))
        deadline = time.monotonic() + 5
        while rig.listener.received < 3 and time.monotonic() < deadline:
            time.sleep(0.01)
        rig.run()
    ids = [json.loads(d)["arbitration_id"] for _, d in by_topic(tmp_path / "bus.mcap")["/can/can0"]]
    assert ids == [0x701, 0x702, 0x703]
    data["devices"]["drives"]["can"] = {"interface": "slcan", "channel": "/dev/ttyACM0"}
    env.write_text(to_toml(data))
    with pytest.raises(ConfigError, match="record: a slcan bus is the core's alone"):
        rigfile.load(env)


@pytest.mark.parametrize("order", [(0x201, 0x202, 0x080), (0x080, 0x202, 0x201)])
def test_a_cycle_is_answered_by_both_rpdos_and_a_sync_in_either_order(order: tuple[int, ...]) -> None:
    wait = CycleWait((1, 2))
    for i, cob in enumerate(order[:2]):
        wait.arrived(i, 5, cob, bytes(6))
    assert wait.answered == 0 and not wait.wait(1, timeout=0.0) and wait.timeouts == [1]
    assert wait.end(1) is None
    wait.arrived(2, 5, order[2], bytes(6))
    wait.arrived(3, 5, 0x181, bytes(6))  # a TPDO: not part of the answer
    assert wait.answered == 1 and wait.wait(1, timeout=0.0) and wait.end(1) == 3
    wait.restart()
    assert wait.answered == 0 and wait.end(1) is None


@pytest.mark.slow
def test_a_terminated_run_still_finishes_its_recording(tmp_path: Path) -> None:
    proc = subprocess.Popen(lead_hil("run", "walk", "--duration", "60", "--realtime", "--out", str(tmp_path)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=project_env())
    assert proc.stdout is not None
    for line in proc.stdout:
        if line.startswith("kinect:"):  # the last port printed: the run is starting
            break
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err  # hil.run.exit_codes
    mcap = tmp_path / "walk-seed0.mcap"
    assert f"wrote {mcap}" in out and "real time" in out
    topics = by_topic(mcap)  # a finished file: the summary is there, the seeking reader opens it
    assert 50 <= len(topics["/serial/encoders/device_to_host"]) < 60 * 250


@pytest.mark.slow
def test_the_laser_s_scans_are_recorded_as_the_host_gets_them(runs: dict[str, Path]) -> None:
    with runs["a"].open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        sensed = [m for _s, _c, _m, m in reader.iter_decoded_messages(["/laser/scan"])]
    with runs["a"].open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        truth = [m for _s, _c, _m, m in reader.iter_decoded_messages(["/truth/laser"])]
    # one truth per scan, and one more at t = 0 (rendered when MD arrived, before the first scan)
    assert len(truth) == len(sensed) + 1 and len(sensed[-1].ranges) == 1081
    s, t = np.array(sensed[-1].ranges), np.array(truth[-1].ranges)  # the last scan and its truth
    assert (sensed[-1].start_angle, sensed[-1].end_angle) == pytest.approx((-3 * np.pi / 4, 3 * np.pi / 4))
    seen = np.isfinite(t) & (t < 10)
    assert seen.sum() > 500 and np.abs(s[seen] - t[seen]).max() <= 0.031  # the sensor's +-30 mm
