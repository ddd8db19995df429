"""The emulated Kinect through the real libOpenNI2: the core's driver opens emu://kinect and receives the
emulator's frames byte for byte (matched by frameIndex, since the live path keeps only the newest frame)."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, lead_hil, project_env
from core.drivers.kinect import KinectConfig, KinectDriver, KinectError
from firmware_emulators.kinect import HFOV, VFOV, DepthTruth, KinectEmulator
from firmware_emulators.kinect_wire import Mode, decode_frame
from hil.kinect_feed import KinectFeed
from hil.openni2_folder import SOCKET_ENV, openni2_folder
from hil.ports.unix_socket import UnixSocketServer


def ramp_scene(t: float, mode: Mode) -> DepthTruth:
    """A tilted plane at 1-3 m that moves with time, so every frame differs."""
    y, x = np.mgrid[0:480, 0:640]
    return DepthTruth(1.0 + x / 640.0 + y / 960.0 + 0.2 * np.sin(3.0 * t))


@pytest.fixture
def feed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    path = tmp_path / "kinect.sock"
    monkeypatch.setenv(SOCKET_ENV, str(path))
    with UnixSocketServer(path) as server, \
            KinectFeed(KinectEmulator(seed=1), server, ramp_scene, keep=200) as f:
        yield f


def read_some(driver: KinectDriver, n: int) -> list:
    frames = []
    while len(frames) < n:
        frame = driver.read(timeout=2.0)
        assert frame is not None, "no frame from emu://kinect within 2 s"
        frames.append(frame)
    return frames


@pytest.mark.parametrize("width,height", [(320, 240), (640, 480)])
def test_core_receives_the_emulators_frames_byte_exact(feed: KinectFeed, width: int, height: int) -> None:
    config = KinectConfig("emu://kinect", str(openni2_folder()), width, height)
    with KinectDriver.open(config) as driver:
        mode = driver.stream.get_video_mode()
        assert (mode.pixelFormat, mode.resolutionX, mode.resolutionY, mode.fps) == (100, width, height, 30)
        assert driver.fov == pytest.approx((HFOV, VFOV), abs=1e-6)
        frames = read_some(driver, 12)
    assert feed.server.connections == 1
    for frame in frames:
        sent = decode_frame(feed.sent[frame.index])
        assert (frame.width, frame.height, frame.stride) == (width, height, 2 * width)
        assert frame.crop_origin is None
        assert frame.timestamp_us == sent.timestamp_us
        assert frame.depth.tobytes() == sent.depth_mm.tobytes()
    indices = [f.index for f in frames]
    stamps = [f.timestamp_us for f in frames]
    assert indices == sorted(set(indices))
    # µs from the emulator's clock: a whole number of 1/30 s ticks
    assert all(abs(s * 30 / 1e6 - round(s * 30 / 1e6)) < 1e-4 for s in stamps)
    # consecutive indices are 1/30 s apart on that clock
    assert all(abs((stamps[k + 1] - stamps[k]) - 1e6 / 30 * (indices[k + 1] - indices[k])) <= 1
               for k in range(len(frames) - 1))


def test_mirroring_and_cropping_are_done_by_the_driver(feed: KinectFeed) -> None:
    config = KinectConfig("emu://kinect", str(openni2_folder()), 320, 240)
    with KinectDriver.open(config) as driver:
        stream = driver.stream
        stream.set_mirroring_enabled(True)
        assert stream.get_mirroring_enabled()
        mirrored = read_some(driver, 3)[-1]
        stream.set_mirroring_enabled(False)
        stream.set_cropping(40, 30, 100, 60)
        cropped = read_some(driver, 3)[-1]
        assert stream.get_int_property(6) == 200  # STRIDE follows the crop width
    full = decode_frame(feed.sent[mirrored.index]).depth_mm
    assert np.array_equal(mirrored.depth, full[:, ::-1])
    full = decode_frame(feed.sent[cropped.index]).depth_mm
    assert (cropped.width, cropped.height, cropped.stride, cropped.crop_origin) == (100, 60, 200, (40, 30))
    assert np.array_equal(cropped.depth, full[30:90, 40:140])


def test_depth_to_world_uses_the_kinect_field_of_view(feed: KinectFeed) -> None:
    from openni import openni2

    config = KinectConfig("emu://kinect", str(openni2_folder()), 320, 240)
    with KinectDriver.open(config) as driver:
        x, y, z = openni2.convert_depth_to_world(driver.stream, 320.0, 0.0, 1000.0)
    # the image's right edge at 1 m is tan(HFOV/2) m to the right, its top edge tan(VFOV/2) m up
    assert (x, y, z) == pytest.approx((1000 * np.tan(HFOV / 2), 1000 * np.tan(VFOV / 2), 1000.0), abs=1.0)


def test_an_unknown_uri_is_a_clear_error() -> None:
    config = KinectConfig("emu://nothing", str(openni2_folder()), 320, 240, file="core.toml")
    with pytest.raises(KinectError, match=r"core.toml: source = 'emu://nothing': cannot open"):
        KinectDriver.open(config)


def test_without_the_emulator_the_stream_does_not_start(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(SOCKET_ENV, str(tmp_path / "nobody-listens.sock"))
    config = KinectConfig("emu://kinect", str(openni2_folder()), 320, 240)
    with pytest.raises(KinectError, match="cannot start the depth stream"):
        KinectDriver.open(config)


def test_any_openni2_program_sees_the_command_lines_emulator(tmp_path: Path) -> None:
    """`lead-hil emulate kinect` in one process, a plain OpenNI2 program (the binding alone, no project
    code) in another: it enumerates the device, opens it with open_any and reads the user's depth."""
    sock = tmp_path / "kinect.sock"
    emulator = subprocess.Popen(lead_hil("emulate", "kinect", "--socket", str(sock)), env=project_env(),
                                cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert emulator.stdout is not None
        banner = emulator.stdout.readline()
        assert f"{SOCKET_ENV}={sock}" in banner
        program = textwrap.dedent(f"""
            import numpy as np
            from openni import openni2
            openni2.initialize({str(openni2_folder())!r})
            print(openni2.Device.enumerate_uris())
            dev = openni2.Device.open_any()
            info = dev.get_device_info()
            print(info.uri, hex(info.usbVendorId), hex(info.usbProductId))
            s = dev.create_depth_stream()
            s.start()
            f = s.read_frame()
            d = np.frombuffer(f.get_buffer_as_uint16(), dtype=np.uint16)
            print(f.width, f.height, f.frameIndex, np.count_nonzero((d > 500) & (d < 2500)))
        """)
        out = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, timeout=60,
                             env=project_env(**{SOCKET_ENV: str(sock)}), cwd=ROOT)
    finally:
        emulator.send_signal(signal.SIGINT)
        assert emulator.wait(timeout=10) == 0
    lines = out.stdout.splitlines()
    assert lines[:2] == ["[b'emu://kinect']", "b'emu://kinect' 0x45e 0x2ae"], out.stderr
    w, h, index, person = (int(v) for v in lines[2].split())
    assert (w, h) == (640, 480) and index >= 1
    assert person > 10000  # the user, 0.6-1.5 m away, fills a good part of the picture


def test_the_source_comes_from_configuration(tmp_path: Path) -> None:
    from core.config import ConfigError, Section

    good = tmp_path / "core.toml"
    good.write_text('[kinect]\nsource = "emu://kinect"\nmode = "640x480"\n')
    config = KinectConfig.from_section(Section.load(good).table("kinect"))
    assert (config.source, config.width, config.height, config.is_file) == ("emu://kinect", 640, 480, False)
    assert config.openni2 == "/usr/lib/x86_64-linux-gnu"
    assert KinectConfig("rec/robot.oni", "x", 320, 240).is_file
    bad = tmp_path / "bad.toml"
    bad.write_text('[kinect]\nsource = "emu://kinect"\nmode = "80x60"\n')
    with pytest.raises(ConfigError, match=r"bad.toml: kinect.mode"):
        KinectConfig.from_section(Section.load(bad).table("kinect"))
    typo = tmp_path / "typo.toml"
    typo.write_text('[kinect]\nsource = "emu://kinect"\nmirror = true\n')
    with pytest.raises(ConfigError, match=r"typo.toml: kinect.mirror"):
        KinectConfig.from_section(Section.load(typo).table("kinect"))


def test_in_lockstep_and_after_garbage_the_driver_resynchronises(tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """No threads: the harness steps the emulator itself and writes garbage between frames; the driver
    plugin finds the next frame's magic and delivers it intact."""
    path = tmp_path / "kinect.sock"
    monkeypatch.setenv(SOCKET_ENV, str(path))
    emu = KinectEmulator(seed=4)
    with UnixSocketServer(path) as server, \
            KinectDriver.open(KinectConfig("emu://kinect", str(openni2_folder()), 320, 240)) as driver:
        rx = b""
        while len(rx) < 16:  # the driver's mode request
            rx += server.read()
        emu.step(0.0, rx)
        assert emu.mode == Mode(320, 240, 30)
        for k, junk in enumerate([b"", b"EMU", b"\x00" * 7 + b"EMUFxx", bytes(range(256))]):
            emu.set_truth(ramp_scene(k / 30, emu.mode))
            (emission,) = emu.step((k + 1) / 30)
            server.write(junk + emission.data)
            frame = driver.read(timeout=2.0)
            sent = decode_frame(emission.data)
            assert frame is not None and frame.index == sent.index == k + 1
            assert frame.depth.tobytes() == sent.depth_mm.tobytes()
