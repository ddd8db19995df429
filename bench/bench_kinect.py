"""The emulated Kinect: the sensing model's cost per frame, and what the core receives through the real
libOpenNI2 in 3 s of wall-clock streaming (frames per second, frames missed and why). The machine is
shared: quote medians, and expect noise."""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np
from timing import median_ms, no_options

from core.drivers.kinect import KinectConfig, KinectDriver
from firmware_emulators.kinect import DepthTruth, KinectEmulator, noise_draws, sense
from firmware_emulators.kinect_wire import Mode
from hil.kinect_feed import KinectFeed
from hil.openni2_folder import SOCKET_ENV, openni2_folder
from hil.ports.unix_socket import UnixSocketServer


def ramp(t: float, mode: Mode) -> DepthTruth:
    y, x = np.mgrid[0:mode.height, 0:mode.width]
    return DepthTruth(1.0 + x / mode.width + y / (2 * mode.height) + 0.1 * np.sin(t))


def stream(width: int, height: int, seconds: float = 3.0) -> str:
    sock = Path(tempfile.mkdtemp(prefix="lead-hil-")) / "kinect.sock"
    os.environ[SOCKET_ENV] = str(sock)
    with UnixSocketServer(sock) as server, KinectFeed(KinectEmulator(), server, ramp) as feed, \
            KinectDriver.open(KinectConfig("emu://kinect", str(openni2_folder()), width, height)) as driver:
        count, first, t_end = 0, None, time.monotonic() + seconds
        while time.monotonic() < t_end:
            frame = driver.read(timeout=1.0)
            if frame is not None:
                first = first or frame.index
                count += 1
        span = (driver.last_index or 0) - (first or 0) + 1
    return (f"{width}x{height}: the core read {count / seconds:.1f} frames/s; {span - count} of {span} frame "
            f"indices missing, {feed.skipped} of them not rendered in time by the emulator")


def main() -> None:
    no_options(__doc__)
    rng = np.random.default_rng(0)
    for w, h in ((320, 240), (640, 480)):
        depth = ramp(0.0, Mode(w, h, 30)).depth
        whole = median_ms(lambda d=depth: sense(d, rng))
        noise = median_ms(lambda s=depth.shape: noise_draws(s, rng))
        numpy_normal = median_ms(lambda s=depth.shape: rng.standard_normal(s, dtype=np.float32))
        print(f"sense() {w}x{h}: {whole:.2f} ms per frame (median), of which the noise draw {noise:.2f} ms "
              f"(numpy's standard_normal: {numpy_normal:.2f} ms, {numpy_normal / noise:.1f}x)")
    for w, h in ((320, 240), (640, 480)):
        print(stream(w, h))


if __name__ == "__main__":
    main()
