"""`lead-hil emulate encoders` in its own process, the core's board driver in this one, over a real pty."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from emulator_process import emulator

from core.description import load
from core.drivers.encoder_board import EncoderBoardDriver
from hil.emulate.encoders import BUTTON_EVERY, START_AT, joint_angles


@pytest.mark.slow
def test_driver_reads_the_scripted_linkage_and_buttons(tmp_path: Path) -> None:
    link = tmp_path / "ttyENC"
    joints = load().linkage.joints
    with emulator("encoders", "--link", str(link), "--seed", "4"):
        drv = EncoderBoardDriver.open(str(link), joints, rate_hz=250)
        try:
            drv.port.write(b"\xa5\x5a\x01\x10\x05\x00\x00garbage")  # noise before the first command
            ident = drv.configure()
            samples: list = []
            for _ in range(2000):  # reads, each bounded by the port timeout
                samples += drv.read()
                if samples and samples[-1].t > START_AT + 0.5:
                    break
        finally:
            drv.close()
    assert ident.protocol == 1 and ident.channels == 8 and ident.rate_hz == 250
    assert drv.stats.gaps == 0 and drv.stats.malformed == 0 and drv.decoder.stats.bad_checksum == 0
    t = np.array([s.t for s in samples])
    assert np.allclose(np.diff(t), 0.004)  # 250 Hz in board time
    settled = [s for s in samples if all(s.ok)]
    assert len(settled) >= len(samples) - 3  # only the first frames lack a complete PWM period
    # joint angles against the script at the board's time: accuracy 0.5 deg plus up to two PWM periods
    # of motion at the sweep's peak rate (38 deg/s)
    err = np.degrees([abs(math.remainder(a - b, 2 * math.pi))
                      for s in settled for a, b in zip(s.theta, joint_angles(s.t), strict=True)])
    assert np.median(err) < 0.5 and np.percentile(err, 99) < 1.2
    assert sum(s.start_presses for s in samples) == 1 and START_AT + 0.5 < BUTTON_EVERY
    assert any(s.start for s in samples)
