"""A real, unmodified OpenNI2 program sees the emulated Kinect: Debian's NiViewer2, headless under Xvfb,
opens emu://kinect, streams from the emulator and draws the depth image."""

from __future__ import annotations

import os
import struct
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import project_env
from firmware_emulators.kinect import KinectEmulator
from hil.emulate.kinect import walking_user
from hil.kinect_feed import KinectFeed
from hil.openni2_folder import SOCKET_ENV, openni2_folder
from hil.ports.unix_socket import UnixSocketServer


def read_xwd(path: Path) -> np.ndarray:
    """An Xvfb framebuffer dump (XWD, 32 bits per pixel, as Xvfb -fbdir writes it) as an RGB array."""
    data = path.read_bytes()
    header = struct.unpack(">25I", data[:100])
    size, width, height = header[0], header[4], header[5]
    bits, line, colours = header[11], header[12], header[19]
    assert bits == 32
    pixels = np.frombuffer(data, np.uint8, line * height, size + 12 * colours).reshape(height, line)
    return pixels[:, : 4 * width].reshape(height, width, 4)[:, :, 2::-1]


@pytest.mark.slow
def test_niviewer2_shows_the_emulated_depth(tmp_path: Path) -> None:
    read_fd, write_fd = os.pipe()
    xvfb = subprocess.Popen(["Xvfb", "-displayfd", str(write_fd), "-screen", "0", "1280x1024x24",
                             "-fbdir", str(tmp_path), "-nolisten", "tcp"], pass_fds=(write_fd,),
                            stderr=subprocess.DEVNULL)
    os.close(write_fd)
    viewer = None
    try:
        display = os.read(read_fd, 64).decode().strip()
        sock = tmp_path / "kinect.sock"
        with UnixSocketServer(sock) as server, \
                KinectFeed(KinectEmulator(seed=2), server, walking_user()) as feed:
            env = project_env(DISPLAY=f":{display}", LD_LIBRARY_PATH=str(openni2_folder()),
                              **{SOCKET_ENV: str(sock)})
            viewer = subprocess.Popen(["NiViewer2"], env=env, cwd=tmp_path, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL)
            deadline = time.monotonic() + 20.0  # wall clock: bounds the wait for a GUI program
            while (feed.last_sent or 0) < 15 and time.monotonic() < deadline and viewer.poll() is None:
                time.sleep(0.1)
            time.sleep(1.0)  # a few frames drawn
            assert viewer.poll() is None, "NiViewer2 exited"
            screen = read_xwd(tmp_path / "Xvfb_screen0")
            assert feed.server.connections >= 1 and (feed.last_sent or 0) >= 15
    finally:
        for proc in (viewer, xvfb):
            if proc is not None:
                proc.terminate()
                proc.wait(timeout=10)
        os.close(read_fd)
    depth_window = screen[:480, :640]  # NiViewer2 draws depth top left
    lit = np.count_nonzero(depth_window.max(axis=2) > 30)
    assert lit > 0.3 * 480 * 640
    assert np.count_nonzero(screen[600:, :].max(axis=2) > 30) < 0.05 * screen[600:, :].size / 3
