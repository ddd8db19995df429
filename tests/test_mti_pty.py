"""`lead-hil emulate mti` in its own process, the core's MTi driver in this one, over a real pty."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
from emulator_process import emulator

from core.drivers.mti import MtiDriver
from core.protocols import xbus
from hil.emulate.mti import swaying_hand


def angle_between(q1: tuple[float, ...], q2: tuple[float, ...]) -> float:
    return 2 * math.acos(min(1.0, abs(float(np.dot(q1, q2)))))


@pytest.mark.slow
@pytest.mark.parametrize(("model", "mtdata2"), [("mti-300", True), ("mti-1g", False)])
def test_driver_configures_and_streams_from_the_emulator(tmp_path: Path, model: str, mtdata2: bool) -> None:
    link = tmp_path / "ttyMTI"
    with emulator("mti", "--model", model, "--link", str(link)):
        drv = MtiDriver.open(str(link))
        try:
            drv.port.write(b"\x00\xfa\xff\x10\x05junk" + xbus.encode(0x30)[:-1] + b"\x00")  # noise first
            info = drv.configure()
            samples: list = []
            for _ in range(400):
                samples += drv.read()
                if len(samples) >= 150:
                    break
        finally:
            drv.close()
    assert info.mtdata2 is mtdata2 and info.rate_hz == pytest.approx(100.0)
    assert info.product_code.startswith("MTi-") and info.device_id
    assert len(samples) >= 150
    assert drv.stats.gaps == 0 and drv.stats.malformed == 0 and drv.decoder.stats.bad_checksum == 0
    # emitted rate in sample time: exactly 10 ms of device clock per counter step
    t = np.array([s.t for s in samples])
    c = np.array([s.counter for s in samples])
    assert np.allclose(np.diff(t), 0.01) and set(np.diff(c)) == {1}
    # the data is the scripted truth at the sample's device time (device clock = emulator start)
    errors = [angle_between(s.q, swaying_hand(s.t).orientation) for s in samples]
    assert max(errors) < math.radians(3.0)
    g = np.array([s.acc for s in samples]).mean(axis=0)
    assert np.linalg.norm(g) == pytest.approx(9.81, rel=0.02)


@pytest.mark.slow
def test_driver_configures_after_the_input_buffer_filled_while_nobody_read(tmp_path: Path) -> None:
    """A host busy elsewhere (the core compiling its kernels on a first start) while the device streams:
    the port's buffer fills, and the reply to GoToConfig would be lost behind stale data."""
    link = tmp_path / "ttyMTI"
    with emulator("mti", "--model", "mti-1g", "--link", str(link)):
        drv = MtiDriver.open(str(link))
        try:
            time.sleep(15.0)  # measured: without the discard, configure failed after 15 s (not after 8 s)
            info = drv.configure()
            samples: list = []
            for _ in range(40):
                samples += drv.read()
                if samples:
                    break
        finally:
            drv.close()
    assert not info.mtdata2 and drv.stats.stale_bytes >= 4000  # a full N_TTY buffer is 4095 bytes
    assert samples  # and it streams again
