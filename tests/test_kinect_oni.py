"""Recording and replay through the real libOpenNI2: the Recorder's file plays back byte-exact through the
core's own driver (Device.open_file), and the project's ONI reader agrees with the library byte for byte."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from test_kinect_live import ramp_scene
from test_oni import FIXTURE

from conftest import ROOT, lead_hil, project_env
from core.drivers.kinect import KinectConfig, KinectDriver
from core.protocols import oni
from firmware_emulators.kinect import KinectEmulator
from firmware_emulators.kinect_wire import decode_frame
from hil.kinect_feed import KinectFeed, record_frames
from hil.openni2_folder import SOCKET_ENV, openni2_folder
from hil.ports.unix_socket import UnixSocketServer

N = 8


def replay(path: Path) -> list:
    """Every frame of an ONI file, read through the core's driver on the library's player."""
    with KinectDriver.open(KinectConfig(str(path), str(openni2_folder()), 320, 240)) as driver:
        assert driver.frames_in_file is not None
        frames = []
        while (frame := driver.read(timeout=2.0)) is not None:
            frames.append(frame)
        assert driver.gaps == 0
        return frames


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list]:
    tmp = tmp_path_factory.mktemp("oni")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(SOCKET_ENV, str(tmp / "kinect.sock"))
        with UnixSocketServer(tmp / "kinect.sock") as server, \
                KinectFeed(KinectEmulator(seed=3), server, ramp_scene, keep=500) as feed:
            feed.budget = 0
            with KinectDriver.open(KinectConfig("emu://kinect", str(openni2_folder()), 320, 240)) as driver:
                record_frames(driver, feed, tmp / "rec.oni", N)
            sent = [decode_frame(feed.sent[i]) for i in sorted(feed.sent)]
    return tmp / "rec.oni", sent


def test_record_then_replay_is_byte_exact(recording: tuple[Path, list]) -> None:
    path, sent = recording
    frames = replay(path)
    assert len(frames) == N == len(sent)
    assert [f.index for f in frames] == list(range(1, N + 1))  # the Recorder's own numbering
    for got, want in zip(frames, sent, strict=True):
        assert (got.width, got.height, got.stride) == (320, 240, 640)
        assert got.depth.tobytes() == want.depth_mm.tobytes()
        # timestamps rebased to the first frame, each the previous plus the live delta (to 1 µs)
        assert abs(got.timestamp_us - (want.timestamp_us - sent[0].timestamp_us)) <= 1


def test_the_project_reader_agrees_with_the_library(recording: tuple[Path, list]) -> None:
    for path in (recording[0], FIXTURE):
        ours = list(oni.read_frames(path))
        theirs = replay(path)
        assert len(ours) == len(theirs) > 0
        for a, b in zip(ours, theirs, strict=True):
            assert (a.index, a.timestamp_us) == (b.index, b.timestamp_us)
            assert (a.width, a.height) == (b.width, b.height)
            assert a.depth.tobytes() == b.depth.tobytes()


def test_our_16zt_encoder_writes_what_the_library_writes(recording: tuple[Path, list]) -> None:
    path, sent = recording
    payloads = [r.payload for r in oni.records(path.read_bytes()) if r.type == oni.NEW_DATA]
    assert [oni.encode_16z(s.depth_mm, table=True) for s in sent] == payloads


def test_the_recorder_padding_is_cut_and_the_file_is_complete(recording: tuple[Path, list]) -> None:
    data = recording[0].read_bytes()
    assert oni.end_offset(data) == len(data)
    (node,) = oni.nodes(data).values()
    assert node.num_frames == N and len(oni.seek_table(data, node)) == N + 1


def test_the_command_line_records_n_frames(tmp_path: Path) -> None:
    out = tmp_path / "cli.oni"
    done = subprocess.run(lead_hil("emulate", "kinect", "--record", str(out), "--frames", "4",
                                   "--socket", str(tmp_path / "k.sock")),
                          capture_output=True, text=True, timeout=120, env=project_env(), cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert f"recorded 4 frames of 320x240 to {out}" in done.stdout
    frames = list(oni.read_frames(out))
    assert [f.index for f in frames] == [1, 2, 3, 4]
    # a person (nearer than the wall 3.5 m behind) is in the picture
    assert all(np.count_nonzero((f.depth > 500) & (f.depth < 2500)) > 2000 for f in frames)
    assert [f.depth.tobytes() for f in replay(out)] == [f.depth.tobytes() for f in frames]
