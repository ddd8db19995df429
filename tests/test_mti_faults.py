"""The MTi's own faults (hil/devices/mti.py): a bias step and a shock read by the emulator's sensor model,
and a reset in measurement, decoded from its bytes as a host would."""

from __future__ import annotations

import numpy as np

from core.protocols import xbus
from core.protocols import xbus_mtdata as mtdata
from core.protocols.xbus import Mid
from firmware_emulators.imu_model import AT_REST, ImuTruth
from firmware_emulators.mti import BOOT_TIME, WAKEUP_WINDOW, MtiEmulator, Settings
from hil.devices.mti import FAULT_KINDS, faulty
from hil.faults.fault import parse
from hil.faults.kind import registry
from hil.faults.sensor import SensorFaults

KINDS = registry(FAULT_KINDS)
LAYOUT = mtdata.LegacyLayout(mtdata.OutputMode.CALIBRATED, mtdata.OutputSettings.SAMPLE_COUNTER)


class Bench:
    """An MTi at rest whose stored configuration (an earlier host's) outputs calibrated data, its faults
    acted as the rig acts them, its bytes decoded as a host would."""

    def __init__(self) -> None:
        self.t = 0.0
        self.emu = MtiEmulator("mti-1g", seed=1)
        self.emu.stored = Settings(output=[], mode=LAYOUT.mode, settings=LAYOUT.settings)
        self.faults: SensorFaults[ImuTruth] = SensorFaults(faulty, lambda f: self.emu.reset(self.t))
        self.truth = self.faults.wrap(lambda: AT_REST)
        self.got: list[tuple[float, xbus.Message]] = []
        self.dec = xbus.XbusDecoder()

    def run(self, until: float) -> None:
        while self.t < until - 1e-9:
            self.t = round(self.t + 0.001, 6)
            self.emu.set_truth(self.truth())
            for e in self.emu.step(self.t, b""):
                self.got += [(e.t, m) for m in self.dec.feed(e.data)]

    def samples(self, a: float, b: float = 1e9) -> list[mtdata.LegacySample]:
        return [mtdata.decode_mtdata(LAYOUT, m.data) for t, m in self.got
                if m.mid == Mid.MTDATA and a <= t < b]


def test_a_bias_step_shifts_the_rate_the_host_reads_while_it_lasts() -> None:
    b = Bench()
    bias = parse("mti.bias@1+1:gyr=0.3", KINDS)
    b.run(1.0)
    b.faults.start(bias)
    b.run(2.0)
    b.faults.end(bias)
    b.run(3.0)
    before, during, after = (float(np.mean([s.gyr[2] for s in b.samples(lo, hi) if s.gyr]))
                             for lo, hi in ((0.7, 1.0), (1.05, 2.0), (2.05, 3.0)))
    assert abs(during - before - 0.3) < 0.01 and abs(after - before) < 0.01


def test_a_shock_beyond_the_range_is_clipped_by_the_sensor() -> None:
    b = Bench()
    b.run(1.0)
    b.faults.start(parse("mti.saturate@1+0.5:axis=x,acc=400", KINDS))
    b.run(1.5)
    ax = [s.acc[0] for s in b.samples(1.05) if s.acc]
    assert ax and max(ax) == min(ax) and 40.0 < ax[0] < 400.0  # pinned at the accelerometer's range


def test_a_reset_in_measurement_wakes_up_again_and_measures_with_the_stored_configuration() -> None:
    b = Bench()
    b.run(1.0)
    b.faults.start(parse("mti.reset@1", KINDS))
    b.run(2.0)
    assert [t for t, m in b.got if m.mid == Mid.WAKEUP] == [BOOT_TIME, 1.0 + BOOT_TIME]
    back = 1.0 + BOOT_TIME + WAKEUP_WINDOW
    data = [t for t, m in b.got if m.mid == Mid.MTDATA]
    assert not [t for t in data if 1.0 < t < back]  # silent while it reboots
    assert [t for t in data if t > back]
