"""StarGazer: codec golden vectors, round trips and resync; emulator geometry; driver in another process."""

from __future__ import annotations

import math
import subprocess
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from conftest import lead_hil, project_env
from core.config import ConfigError
from core.description import wrap_pi
from core.drivers.serialport import open_port
from core.drivers.stargazer import (
    Landmark,
    LandmarkMap,
    StarGazerConfig,
    StarGazerDriver,
    StarGazerFix,
    locate,
)
from core.protocols import stargazer as sg
from core.protocols.stargazer import Message, Pose, StarGazerDecoder
from firmware_emulators.stargazer import StarGazer, StarGazerTruth
from hil.ports.pty import PtyPort

MAP = LandmarkMap.load()


def test_golden_messages_of_the_guide() -> None:
    assert sg.read("Version") == b"~@Version`"
    assert sg.write("MarkType", "HLD1L") == b"~#MarkType|HLD1L`"
    assert sg.command("CalcStart") == b"~#CalcStart`"
    assert Message("#", "MarkType", ("HLD1L",)).ack().encode() == b"~!MarkType|HLD1L`"
    assert sg.DEAD_ZONE.encode() == b"~*DeadZone`" and sg.PARAMETER_UPDATE.encode() == b"~!ParameterUpdate`"
    got = StarGazerDecoder().feed(b"~$MarkHeight|2400`~*MAPID|24836`~^I24836|+150.23|-33.12|+12.00|190.00`")
    assert got == [Message("$", "MarkHeight", ("2400",)), Message("*", "MAPID", ("24836",)),
                   Pose(24836, 150.23, -33.12, 12.0, 190.0)]
    assert Pose(594, -3.5, 10.0, -20.25, 190.0).encode() == b"~^I594|-3.50|+10.00|-20.25|190.00`"


def test_the_landmark_map_is_16_on_a_1_m_grid_at_2_5_m() -> None:
    marks = list(MAP.landmarks.values())
    assert len(marks) == 16 and {m.z for m in marks} == {2.5}
    assert sorted({m.x for m in marks}) == [1.0, 2.0, 3.0, 4.0]
    assert sorted({m.y for m in marks}) == [1.5, 2.5, 3.5, 4.5]


def test_map_errors_name_the_key(tmp_path: Path) -> None:
    p = tmp_path / "m.toml"
    p.write_text("height = 2.5\n[[landmark]]\nid = 1\nx = 0\ny = 0\n[[landmark]]\nid = 1\nx = 1\ny = 0\n")
    with pytest.raises(ConfigError, match=r"landmark\[1\]\.id: landmark 1 is listed twice"):
        LandmarkMap.load(p)
    p.write_text("height = 2.5\n[[landmark]]\nid = 1\nx = 0\ny = 0\nyaw = 3\n")
    with pytest.raises(ConfigError, match=r"landmark\[0\]\.yaw: unknown key"):
        LandmarkMap.load(p)


def cents(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi).map(lambda v: round(v, 2))


poses = st.builds(Pose, st.integers(0, 99999), cents(-180, 180), cents(-9999, 9999), cents(-9999, 9999),
                  cents(0, 9999), st.sampled_from("IFZ"))
names = st.from_regex(r"[A-Za-z]{1,12}", fullmatch=True)
fields = st.lists(st.from_regex(r"[A-Za-z0-9.+-]{1,8}", fullmatch=True), max_size=2).map(tuple)
messages = st.builds(Message, st.sampled_from(sg.KINDS[:-1]), names, fields)


@given(st.lists(st.one_of(poses, messages), max_size=20), st.lists(st.integers(0, 2000), max_size=10))
def test_round_trip_in_any_chunking(frames: list[Message | Pose], cuts: list[int]) -> None:
    wire = b"".join(f.encode() for f in frames)
    d = StarGazerDecoder()
    out, last = [], 0
    for c in [*sorted(c % (len(wire) + 1) for c in cuts), len(wire)]:
        out += d.feed(wire[last:c])
        last = c
    assert out == frames and d.stats.dropped_bytes == 0


@given(st.lists(poses, min_size=3, max_size=10, unique_by=lambda p: p.marker_id), st.binary(max_size=60),
       st.data())
def test_garbage_costs_at_most_the_frame_it_hits(frames: list[Pose], garbage: bytes,
                                                 data: st.DataObject) -> None:
    wires = [f.encode() for f in frames]
    k = data.draw(st.integers(0, len(wires) - 1))
    at = data.draw(st.integers(0, len(wires[k])))
    wires[k] = wires[k][:at] + garbage + wires[k][at:]
    d = StarGazerDecoder()
    out = d.feed(b"".join(wires) + sg.DEAD_ZONE.encode())
    others = [f for i, f in enumerate(frames) if i != k and i != k + 1]
    assert [f for f in out if f in others] == others  # the rest all survive, in order
    assert out[-1] == sg.DEAD_ZONE or b"~" in garbage
    if len([f for f in out if f in frames]) < len(frames):  # the damaged frame was dropped, or (there
        # is no checksum in this protocol) it still parsed, as something else
        assert d.stats.dropped_bytes > 0 or any(f not in frames and f != sg.DEAD_ZONE for f in out)


def step_until(dev: StarGazer, until: float, rx: dict[float, bytes],
               dt: float = 0.01) -> list[Message | Pose]:
    d = StarGazerDecoder()
    out = []
    for k in range(round(until / dt) + 1):
        t = k * dt
        out += [f for e in dev.step(t, rx.get(round(t, 2), b"")) for f in d.feed(e.data)]
    return out


@given(x=st.floats(0.8, 4.2), y=st.floats(1.3, 4.7), h=st.floats(-math.pi, math.pi),
       mount=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)))
def test_emulator_and_driver_geometry_invert_each_other(x: float, y: float, h: float,
                                                         mount: tuple[float, float]) -> None:
    tilted = [replace(m, yaw=0.1 * i) for i, m in enumerate(MAP.landmarks.values())]
    dev = StarGazer(tilted, mount_xy=mount, position_sigma_cm=0.0, angle_sigma_deg=0.0,
                    fov_half_angle=math.radians(40))
    dev.set_truth(StarGazerTruth(x, y, h, 0.6))
    (pose,) = [f for f in step_until(dev, 0.1, {0.0: sg.command("CalcStart")}) if isinstance(f, Pose)]
    fix = locate(pose, 0.1, LandmarkMap({m.id: m for m in tilted}), mount)
    assert fix is not None
    assert fix.x == pytest.approx(x, abs=2e-4) and fix.y == pytest.approx(y, abs=2e-4)  # 0.01 cm printing
    assert abs(wrap_pi(fix.heading - h)) < 2e-4 and fix.height == pytest.approx(1.9)


def test_emulator_protocol_dead_zone_and_height_calc() -> None:
    dev = StarGazer(list(MAP.landmarks.values()), update_delay=0.5)
    dev.set_truth(StarGazerTruth(-3.0, -3.0, 0.0, 0.6))  # outside the grid: nothing in view
    script = {0.0: sg.read("MarkHeight") + sg.write("IDNum", "16"), 0.1: sg.command("SetEnd"),
              0.2: sg.command("CalcStart"), 0.55: sg.read("IDNum")}
    out = step_until(dev, 1.0, script)
    assert out[:4] == [Message("!", "MarkHeight"), Message("$", "MarkHeight", ("2400",)),
                       Message("!", "IDNum", ("16",)), Message("!", "SetEnd")]
    assert sg.PARAMETER_UPDATE in out and Message("$", "IDNum", ("16",)) in out
    assert out.count(sg.DEAD_ZONE) == 8  # 10 Hz from 0.3 s to 1.0 s
    dev.set_truth(StarGazerTruth(2.0, 2.5, 0.0, 0.6))
    out = step_until(dev, 1.5, {0.0: sg.command("CalcStop"), 0.05: sg.command("CalcStop"),
                                0.1: sg.command("HeightCalc")})
    assert out[0] == Message("!", "CalcStop")  # the first CalcStop was missed, as the guide warns
    assert [f.mode for f in out if isinstance(f, Pose)] == ["Z"] * 10 and out[-1] == sg.PARAMETER_UPDATE
    assert dev.params["MarkHeight"] == "1900"
    assert step_until(dev, 0.05, {0.0: b"~#Nonsense`~@Nope`"}) == [] and dev.ignored == 2


@pytest.fixture
def emulator(tmp_path: Path) -> Iterator[Path]:
    link = tmp_path / "ttySG"
    argv = lead_hil("emulate", "stargazer", "--link", str(link), "--circle", "0.5", "--update-delay", "0.3")
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True, env=project_env())
    try:
        assert proc.stdout is not None
        assert "StarGazer emulator on" in proc.stdout.readline()
        yield link
    finally:
        proc.terminate()
        assert proc.wait(10) == 0


def test_driver_follows_the_robot_across_processes(emulator: Path, tmp_path: Path) -> None:
    cfg = tmp_path / "stargazer.toml"
    landmarks = Path(sg.__file__).parents[1] / "data" / "landmarks.toml"
    cfg.write_text(f'port = "{emulator}"\nmap = "{landmarks}"\nbyte_gap = 0.002\nread_timeout = 0.02\n')
    drv = StarGazerDriver.from_config(StarGazerConfig.load(cfg))
    try:
        drv.start()
        fixes: list[StarGazerFix] = []
        for _ in range(400):
            fixes += drv.poll()
            if len(fixes) >= 12:
                break
        drv.stop_calc()
    finally:
        drv.link.close()
    assert len(fixes) >= 12 and drv.stats.dead_zone == 0 and drv.decoder.stats.dropped_bytes == 0
    assert [round(f.t, 6) for f in fixes] == [round(0.1 * (i + 1), 6) for i in range(len(fixes))]
    for f in fixes:  # on the circle of radius 0.5 m about (2.5, 3.0), heading along it
        assert math.hypot(f.x - 2.5, f.y - 3.0) == pytest.approx(0.5, abs=0.05)
        along = math.atan2(f.y - 3.0, f.x - 2.5) + math.pi / 2
        assert abs(wrap_pi(f.heading - along)) < math.radians(5)  # 0.5 deg noise, and 1 cm on a 0.5 m radius


def test_driver_survives_garbage_and_unknown_landmarks() -> None:
    wire = (b"\x00\xff~^I594|+1.00|+2.00|+3.00|190.00`garbage~*DeadZone`~^I999|+1|+2|+3|190`~^I5"
            b"~^I594|+0.00|+0.00|+0.00|190.00`~*MAPID|7`")
    with PtyPort() as pty:
        link = open_port(pty.slave_path, 115200, timeout=0.02)
        try:
            drv = StarGazerDriver(link, MAP)
            pty.write(wire)
            fixes: list[StarGazerFix] = []
            for _ in range(20):
                fixes += drv.poll()
        finally:
            link.close()
    got = [(round(f.t, 6), round(f.x, 9), round(f.y, 9), f.landmark) for f in fixes]
    assert got == [(0.1, 1.02, 1.53, 594), (0.4, 1.0, 1.5, 594)]  # x, y in cm from landmark 594 at (1, 1.5)
    assert fixes[1] == StarGazerFix(0.4, 1.0, 1.5, 0.0, 594, 1.9)
    st_ = drv.stats
    assert (st_.results, st_.dead_zone, st_.unknown_landmark, st_.other) == (4, 1, 1, 1)
    # dropped: \x00\xff, "garbage", and the broken "~^I5"
    assert drv.decoder.stats.dropped_bytes == 2 + 7 + 4 and drv.decoder.stats.malformed == 1


def test_landmark_dataclass_fits_the_emulator() -> None:
    lm = Landmark(1, 0.0, 0.0, 2.5, 0.0)
    dev = StarGazer([lm])
    dev.set_truth(StarGazerTruth(0.1, 0.0, 0.0, 0.6))
    out = step_until(dev, 0.1, {0.0: sg.command("CalcStart")})
    assert any(isinstance(f, Pose) and f.marker_id == 1 for f in out)


def test_a_frame_over_the_message_limit_or_an_angle_past_a_turn_is_no_pose() -> None:
    huge = b"~^I1|" + b"9" * 310 + b"|+1.00|+2.00|190.00`"  # 1e310 -> inf degrees, in one read
    long_ok = b"~^I1|+1" + b"0" * 70 + b".00|+1.00|+2.00|190.00`"  # digits a float takes, past 80 bytes
    d = StarGazerDecoder()
    assert d.feed(huge + long_ok + b"~^I1|+400.00|+1.00|+2.00|190.00`") == []
    assert d.stats.malformed == 3 and d.stats.dropped_bytes == d.stats.bytes_in
    assert d.feed(Pose(1, 179.5, 1.0, 2.0, 190.0).encode()) == [Pose(1, 179.5, 1.0, 2.0, 190.0)]


def test_a_driver_fed_an_absurd_angle_keeps_going() -> None:
    with PtyPort() as pty:
        link = open_port(pty.slave_path, 115200, timeout=0.02)
        try:
            drv = StarGazerDriver(link, MAP)
            pty.write(b"~^I594|" + b"9" * 310 + b"|+0.00|+0.00|190.00`~^I594|+0.00|+0.00|+0.00|190.00`")
            fixes: list[StarGazerFix] = []
            for _ in range(20):
                fixes += drv.poll()
        finally:
            link.close()
    assert [f.landmark for f in fixes] == [594] and drv.decoder.stats.malformed == 1


def test_a_half_message_times_out_on_the_devices_clock() -> None:
    dev = StarGazer(list(MAP.landmarks.values()))
    assert dev.step(0.0, b"~@MarkTy") == [] and dev.step(3.0, b"pe`") == []  # 3 s on: not one message
    assert dev.command_stats.other == {"timed_out": 1}
    assert dev.step(3.5, b"~@MarkTy") == [] and [e.data for e in dev.step(4.5, b"pe`")] == [
        b"~!MarkType`", b"~$MarkType|HLD1L`"]  # 1 s apart: a host pacing its bytes (byte_gap)
