"""The MTi emulator stepped in lockstep: states, replies and error codes, output clocks in sample time."""

from __future__ import annotations

import itertools
import math
import struct

import numpy as np
import pytest
import serial

from core.drivers.mti import MtiDriver, MtiError
from core.drivers.serialport import open_port
from core.protocols import xbus
from core.protocols import xbus_mtdata as mtdata
from core.protocols import xbus_mtdata2 as mtdata2
from core.protocols.xbus import ErrorCode, Mid
from core.protocols.xbus_mtdata2 import DataId, Fmt
from firmware_emulators.imu_model import AT_REST, MTI_300, ImuModel, ImuTruth, quat_to_matrix
from firmware_emulators.mti import BOOT_TIME, WAKEUP_WINDOW, MtiEmulator
from firmware_emulators.rx_timeout import HALF_FRAME_TIMEOUT
from hil.ports.pty import PtyPort

DT = 0.001


def run(emu: MtiEmulator, t0: float, t1: float, sends: dict[float, bytes] | None = None
        ) -> list[tuple[float, xbus.Message]]:
    """Step from t0 to t1; `sends` maps a time to host bytes. Returns (emission time, message)."""
    sends = dict(sends or {})
    out, dec = [], xbus.XbusDecoder()
    n = round((t1 - t0) / DT)
    for i in range(1, n + 1):
        t = t0 + i * DT
        rx = b"".join(sends.pop(k) for k in sorted(sends) if k <= t)
        for e in emu.step(t, rx):
            out += [(e.t, m) for m in dec.feed(e.data)]
    assert dec.stats.dropped_bytes == 0
    return out


def configured(model: str, **kw: float) -> MtiEmulator:
    """An emulator that has booted and was put in Config by the host."""
    emu = MtiEmulator(model, **kw)  # type: ignore[arg-type]
    got = run(emu, 0.0, 0.2, {BOOT_TIME + 0.01: xbus.encode(Mid.WAKEUP_ACK)})
    assert [m.mid for _, m in got] == [Mid.WAKEUP]
    return emu


def at_921600(emu: MtiEmulator, t: float) -> float:
    """Set 921600 baud, Reset to apply it, catch the WakeUp; returns the time it is in Config again."""
    ask(emu, t, Mid.BAUDRATE, b"\x80")
    got = run(emu, t + 0.01, t + 0.2, {t + 0.01: xbus.encode(Mid.RESET),
                                       t + 0.01 + BOOT_TIME + 0.05: xbus.encode(Mid.WAKEUP_ACK)})
    assert [m.mid for _, m in got] == [Mid.RESET_ACK, Mid.WAKEUP] and emu.baudrate == 921600
    return t + 0.2


def ask(emu: MtiEmulator, t: float, mid: int, data: bytes = b"") -> xbus.Message:
    got = run(emu, t, t + 0.01, {t: xbus.encode(xbus.Message(mid, data))})
    replies = [m for _, m in got if m.mid not in (Mid.MTDATA, Mid.MTDATA2)]
    assert len(replies) == 1, replies
    return replies[0]


def test_power_up_without_host_goes_to_measurement_after_the_wakeup_window() -> None:
    emu = MtiEmulator("mti-300")
    got = run(emu, 0.0, 1.0)
    assert got[0] == (BOOT_TIME, xbus.Message(Mid.WAKEUP))
    data = [(t, m) for t, m in got if m.mid == Mid.MTDATA2]
    assert data and data[0][0] > BOOT_TIME + WAKEUP_WINDOW
    items = mtdata2.decode_mtdata2(data[0][1].data)  # the factory output configuration
    assert [mtdata2.base_id(x) for x in items] == [DataId.PACKET_COUNTER, DataId.SAMPLE_TIME_FINE,
                                                DataId.QUATERNION, DataId.STATUS_WORD]


def test_wakeup_ack_keeps_it_in_config_and_the_identity_replies() -> None:
    emu = configured("mti-300")
    assert run(emu, 0.2, 1.5) == []  # no data in Config
    assert ask(emu, 1.5, Mid.REQ_DID) == xbus.Message(Mid.DEVICE_ID, struct.pack(">I", 0x03700456))
    assert ask(emu, 1.6, Mid.REQ_PRODUCT_CODE).data == b"MTi-300-2A8G4"
    assert len(ask(emu, 1.7, Mid.REQ_FW_REV).data) == 3
    conf = ask(emu, 1.8, Mid.REQ_CONFIGURATION)
    assert conf.mid == Mid.CONFIGURATION and len(conf.data) == 118


@pytest.mark.parametrize(("mid", "data", "code"), [
    (0x77, b"", ErrorCode.INVALID_MESSAGE),  # unknown message
    (Mid.OUTPUT_MODE, b"\x00\x04", ErrorCode.INVALID_MESSAGE),  # legacy message on an MTData2 device
    (Mid.BAUDRATE, b"\x55", ErrorCode.INVALID_BAUDRATE),
    (Mid.REQ_DID, b"\x01", ErrorCode.INVALID_PARAMETER),
    (Mid.OUTPUT_CONFIGURATION, struct.pack(">HH", 0x3010, 50), ErrorCode.INVALID_PARAMETER),  # no barometer
    (Mid.OUTPUT_CONFIGURATION, struct.pack(">HH", DataId.ACCELERATION, 0), ErrorCode.INVALID_PARAMETER),
    (Mid.OUTPUT_CONFIGURATION, b"\x40\x20\x00", ErrorCode.INVALID_PARAMETER),
])
def test_error_replies(mid: int, data: bytes, code: int) -> None:
    emu = configured("mti-300")
    assert ask(emu, 0.3, mid, data) == xbus.Message(Mid.ERROR, bytes((code,)))


def test_measurement_state_accepts_only_gotoconfig_and_reset() -> None:
    emu = configured("mti-300")
    assert ask(emu, 0.3, Mid.GOTO_MEASUREMENT).mid == Mid.GOTO_MEASUREMENT_ACK
    got = run(emu, 0.4, 0.41, {0.4: xbus.encode(Mid.REQ_DID)})
    assert xbus.Message(Mid.ERROR, b"\x04") in [m for _, m in got]
    got = run(emu, 0.5, 0.52, {0.5: xbus.encode(Mid.GOTO_CONFIG)})
    assert got[-1][1].mid == Mid.GOTO_CONFIG_ACK
    assert run(emu, 0.52, 0.7) == []


def test_baudrate_change_applies_at_reset_and_settings_survive_it() -> None:
    emu = configured("mti-300")
    assert ask(emu, 0.3, Mid.BAUDRATE, b"\x80").mid == 0x19
    assert emu.baudrate == 115200
    cfg = xbus.encode_output_configuration([(DataId.PACKET_COUNTER, 0xFFFF), (DataId.RATE_OF_TURN, 50)])
    ask(emu, 0.4, Mid.OUTPUT_CONFIGURATION, cfg)
    got = run(emu, 0.5, 0.7, {0.5: xbus.encode(Mid.RESET)})
    assert [m.mid for _, m in got] == [Mid.RESET_ACK, Mid.WAKEUP]
    assert emu.baudrate == 921600
    got = run(emu, 0.7, 1.5)
    assert [mtdata2.base_id(x) for x in mtdata2.decode_mtdata2(got[0][1].data)] == [DataId.PACKET_COUNTER,
                                                                              DataId.RATE_OF_TURN]


def test_output_configuration_ack_carries_what_is_used() -> None:
    emu = configured("mti-300")
    wanted = [(DataId.PACKET_COUNTER, 1), (DataId.QUATERNION | Fmt.FP1632, 90), (DataId.ACCELERATION, 0xFFFF)]
    ack = ask(emu, 0.3, Mid.OUTPUT_CONFIGURATION, xbus.encode_output_configuration(wanted))
    assert xbus.decode_output_configuration(ack.data) == [
        (DataId.PACKET_COUNTER, 0xFFFF), (DataId.QUATERNION | Fmt.FP1632, 100), (DataId.ACCELERATION, 400)]


@pytest.mark.parametrize("ppm", [0.0, 150.0])
def test_per_item_frequencies_in_sample_time(ppm: float) -> None:
    emu = configured("mti-300", clock_ppm=ppm)
    t = at_921600(emu, 0.3)
    cfg = [(DataId.PACKET_COUNTER, 0xFFFF), (DataId.SAMPLE_TIME_FINE, 0xFFFF),
           (DataId.ACCELERATION, 400), (DataId.QUATERNION, 100), (DataId.TEMPERATURE, 1)]
    ask(emu, t, Mid.OUTPUT_CONFIGURATION, xbus.encode_output_configuration(cfg))
    ask(emu, t + 0.1, Mid.GOTO_MEASUREMENT)
    got = [(t, mtdata2.decode_mtdata2(m.data)) for t, m in run(emu, t + 0.11, t + 2.11)]
    assert emu.tx_overflow == 0
    stf = np.array([i[DataId.SAMPLE_TIME_FINE] for _, i in got])
    assert set(np.diff(stf)) == {25}  # 400 Hz in 10 kHz ticks
    assert np.all(np.diff([i[DataId.PACKET_COUNTER] for _, i in got]) == 1)
    quat_ticks = [i[DataId.SAMPLE_TIME_FINE] for _, i in got if DataId.QUATERNION in i]
    assert set(np.diff(quat_ticks)) == {100}
    assert sum(DataId.TEMPERATURE in i for _, i in got) == 2
    # The device clock against the harness clock: ticks per harness second = 10 kHz * (1 + ppm)
    times = np.array([t for t, _ in got])
    slope = np.polyfit(times, stf, 1)[0]
    assert slope == pytest.approx(10_000 * (1 + ppm * 1e-6), rel=2e-6)


def test_emissions_never_overlap_on_the_line() -> None:
    emu = configured("mti-300")
    cfg = [(x, 400) for x in (DataId.PACKET_COUNTER, DataId.QUATERNION | Fmt.FLOAT64,
                              DataId.ROTATION_MATRIX | Fmt.FLOAT64, DataId.ACCELERATION,
                              DataId.RATE_OF_TURN, DataId.MAGNETIC_FIELD)]
    ask(emu, 0.3, Mid.OUTPUT_CONFIGURATION, xbus.encode_output_configuration(cfg))
    ask(emu, 0.4, Mid.GOTO_MEASUREMENT)
    got = run(emu, 0.41, 1.41)
    sizes = [len(xbus.encode(m)) for _, m in got]
    for (t0, _), (t1, _), n in zip(got, got[1:], sizes, strict=False):
        assert t1 >= t0 + n * 10 / 115200 - 1e-12
    # 165-byte packets at 400 Hz need 660 kbit/s: 115200 baud carries 70 of them a second, the rest is
    # lost and the packet counter shows it
    assert sizes[0] == 165 and len(got) == pytest.approx(11520 / 165, rel=0.05)
    assert emu.tx_overflow == pytest.approx(400 - len(got), abs=2)
    counters = [mtdata2.decode_mtdata2(m.data)[DataId.PACKET_COUNTER] for _, m in got]
    assert max(np.diff(counters)) > 1


def test_first_generation_uses_legacy_mtdata() -> None:
    emu = configured("mti-1g")
    cfg = xbus.encode_output_configuration([(DataId.QUATERNION, 100)])
    assert ask(emu, 0.3, Mid.OUTPUT_CONFIGURATION, cfg) == xbus.Message(Mid.ERROR, b"\x04")
    assert ask(emu, 0.31, Mid.PERIOD, struct.pack(">H", 224)) == xbus.Message(Mid.ERROR, b"\x03")
    assert ask(emu, 0.32, Mid.OUTPUT_MODE, struct.pack(">H", 0x4000)).mid == Mid.ERROR  # raw: not here
    for t, mid, data in [(0.33, Mid.OUTPUT_MODE, struct.pack(">H", 0x0806)),
                         (0.34, Mid.OUTPUT_SETTINGS, struct.pack(">I", 1)),
                         (0.35, Mid.PERIOD, struct.pack(">H", 450)),
                         (0.36, Mid.SKIP_FACTOR, struct.pack(">H", 1))]:
        assert ask(emu, t, mid, data) == xbus.Message(mid + 1)
    assert ask(emu, 0.37, Mid.REQ_DATA_LENGTH).data == struct.pack(">H", 55)
    conf = xbus.decode_configuration(ask(emu, 0.38, Mid.REQ_CONFIGURATION).data)
    assert (conf.period, conf.skip_factor, conf.output_mode, conf.output_settings) == (450, 1, 0x0806, 1)
    ask(emu, 0.39, Mid.GOTO_MEASUREMENT)
    layout = mtdata.LegacyLayout(0x0806, 1)
    got = [(t, mtdata.decode_mtdata(layout, m.data)) for t, m in run(emu, 0.4, 1.4)]
    counters = np.array([s.sample_counter for _, s in got])
    assert set(np.diff(counters)) == {2}  # 256 Hz samples, every second one sent
    assert len(got) == pytest.approx(128, abs=1)
    assert all(s.orientation is not None and len(s.orientation) == 4 for _, s in got)


def test_sensor_model_noise_bias_saturation_and_drift() -> None:
    model = ImuModel(MTI_300, seed=3)
    ts = np.arange(0.0, 20.0, 0.01)
    readings = [model.sample(float(t), AT_REST) for t in ts]
    gyr = np.array([r.gyr for r in readings])
    expected_sigma = MTI_300.gyr_noise_density * math.sqrt(MTI_300.gyr_bandwidth)
    assert np.std(gyr[:, 2]) == pytest.approx(expected_sigma, rel=0.15)
    acc = np.array([r.acc for r in readings])
    assert np.allclose(acc.mean(axis=0), [0, 0, 9.81], atol=4 * MTI_300.acc_bias)
    lsb = 2 * MTI_300.acc_range / 2 ** 16
    assert np.allclose(acc / lsb, np.round(acc / lsb))  # quantised
    # heading drifts; roll and pitch do not
    yaw = [2 * math.atan2(r.q[3], r.q[0]) for r in readings]
    assert abs(np.mean(yaw[-100:])) > abs(np.mean(yaw[:100]))
    walk_5_sigma = 5 * MTI_300.heading_walk * math.sqrt(20.0)
    assert abs(np.mean(yaw[-100:])) == pytest.approx(MTI_300.heading_drift * 20, abs=walk_5_sigma)
    spin = model.sample(20.01, ImuTruth((0, 0, 9.81), (0, 0, 20.0), (1, 0, 0, 0)))
    assert spin.gyr[2] == pytest.approx(MTI_300.gyr_range, rel=1e-3) and spin.clipped[5]
    assert readings[0].orientation_valid is False and readings[-1].orientation_valid


def test_driver_counts_gaps_and_survives_corruption() -> None:
    """Real MTData2 from the emulator, with packets removed and bytes flipped, fed to the driver."""
    emu = configured("mti-300")
    ask(emu, 0.3, Mid.GOTO_MEASUREMENT)
    frames = [xbus.encode(m) for _, m in run(emu, 0.31, 1.31)]
    assert len(frames) == 100
    del frames[10:13]  # three packets lost
    frames[50] = frames[50][:5] + bytes([frames[50][5] ^ 0x40]) + frames[50][6:]  # bad checksum
    frames.insert(70, b"\x00\xfa\x13garbage")
    drv = MtiDriver(serial.serial_for_url("loop://", timeout=0.01))
    samples = drv.feed(b"".join(frames))
    assert len(samples) == 96
    assert drv.stats.gaps == 2 and drv.stats.missed == 4  # the lost three, and the corrupted one
    assert drv.decoder.stats.bad_checksum == 1 and drv.decoder.stats.dropped_bytes >= 10
    assert all(b.t - a.t == pytest.approx(0.01) for a, b in itertools.pairwise(samples)
               if b.counter == a.counter + 1)


def test_every_mtdata2_item_agrees_with_the_others() -> None:
    """One packet of everything: Euler angles, matrix and quaternion describe one orientation, free
    acceleration is the specific force less gravity, deltas integrate over the item's interval, and the
    NED/NWU frame bits turn the global frame."""
    emu = configured("mti-300")
    t = at_921600(emu, 0.3)
    ids = [DataId.PACKET_COUNTER, DataId.SAMPLE_TIME_FINE, DataId.SAMPLE_TIME_COARSE, DataId.TEMPERATURE,
           DataId.QUATERNION | Fmt.FLOAT64, DataId.ROTATION_MATRIX | Fmt.FP1632,
           DataId.EULER_ANGLES | Fmt.FP1220,
           DataId.QUATERNION | mtdata2.Frame.NED, DataId.QUATERNION | mtdata2.Frame.NWU, DataId.ACCELERATION,
           DataId.FREE_ACCELERATION, DataId.RATE_OF_TURN, DataId.DELTA_V, DataId.DELTA_Q,
           DataId.MAGNETIC_FIELD, DataId.STATUS_WORD, DataId.STATUS_BYTE]
    ask(emu, t, Mid.OUTPUT_CONFIGURATION, xbus.encode_output_configuration([(x, 100) for x in ids]))
    yaw = math.radians(30.0)
    q_true = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    emu.set_truth(ImuTruth((0.0, 0.0, 9.81), (0.0, 0.0, 0.5), q_true))
    ask(emu, t + 0.1, Mid.GOTO_MEASUREMENT)
    _, msg = run(emu, t + 0.11, t + 0.13)[-1]
    items = mtdata2.decode_mtdata2(msg.data)
    assert set(items) == set(ids)
    q = np.array(items[DataId.QUATERNION | Fmt.FLOAT64])
    m = np.array(items[DataId.ROTATION_MATRIX | Fmt.FP1632]).reshape(3, 3)  # row-major
    assert np.allclose(m, quat_to_matrix(q), atol=1e-6)
    roll, pitch, yaw_deg = items[DataId.EULER_ANGLES | Fmt.FP1220]
    assert abs(roll) < 2 and abs(pitch) < 2 and yaw_deg == pytest.approx(30.0, abs=2.0)
    ned = quat_to_matrix(np.array(items[DataId.QUATERNION | mtdata2.Frame.NED]))
    nwu = quat_to_matrix(np.array(items[DataId.QUATERNION | mtdata2.Frame.NWU]))
    enu = quat_to_matrix(q)
    assert np.allclose(ned, np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]]) @ enu, atol=1e-5)
    assert np.allclose(nwu, np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 1]]) @ enu, atol=1e-5)
    acc = np.array(items[DataId.ACCELERATION])
    assert np.allclose(items[DataId.FREE_ACCELERATION], enu @ acc - [0, 0, 9.81], atol=1e-4)
    assert np.allclose(items[DataId.DELTA_V], acc * 0.01, atol=1e-6)
    dq = items[DataId.DELTA_Q]
    assert 2 * math.asin(dq[3]) == pytest.approx(items[DataId.RATE_OF_TURN][2] * 0.01, rel=1e-4)
    assert items[DataId.SAMPLE_TIME_FINE] // 10_000 == items[DataId.SAMPLE_TIME_COARSE]
    status = items[DataId.STATUS_WORD]
    assert status & 0x3 == 0x3 and items[DataId.STATUS_BYTE] == status & 0xFF  # self-test, orientation ok


def test_driver_says_so_when_no_mti_answers() -> None:
    with PtyPort() as port:
        drv = MtiDriver(open_port(port.slave_path, 115200, timeout=0.01), idle_reads=3)
        with pytest.raises(MtiError, match="GOTO_CONFIG: no reply"):
            drv.configure()
        drv.close()


def test_driver_unwraps_the_packet_counter_and_sample_time() -> None:
    """PacketCounter wraps at 2^16 and SampleTimeFine at 2^32 ticks (119 h): no gap, time goes on."""
    def packet(pc: int, stf: int) -> bytes:
        return xbus.encode(Mid.MTDATA2, mtdata2.encode_mtdata2([(DataId.PACKET_COUNTER, pc),
                                                                (DataId.SAMPLE_TIME_FINE, stf)]))
    start = 2 ** 32 - 200
    stream = b"".join(packet((65534 + i) % 65536, (start + 100 * i) % 2 ** 32) for i in range(4))
    samples = MtiDriver(serial.serial_for_url("loop://")).feed(stream)
    assert [s.counter for s in samples] == [65534, 65535, 65536, 65537]
    assert np.allclose(np.diff([s.t for s in samples]), 0.01) and samples[-1].t > 2 ** 32 / 10_000


def test_a_device_that_restarts_keeps_the_time_line_going() -> None:
    """After a restart the counter and SampleTimeFine begin again near 0: not a wrap ahead."""
    def packet(pc: int, stf: int) -> bytes:
        return xbus.encode(Mid.MTDATA2, mtdata2.encode_mtdata2([(DataId.PACKET_COUNTER, pc),
                                                                (DataId.SAMPLE_TIME_FINE, stf)]))
    stream = b"".join(packet(30000 + i, 3_000_000 + 100 * i) for i in range(3))
    stream += b"".join(packet(i, 100 * i) for i in range(3))  # the first is refused until the next agrees
    drv = MtiDriver(serial.serial_for_url("loop://"))
    samples = drv.feed(stream)
    assert [s.counter for s in samples] == [30000, 30001, 30002, 30004, 30005]
    assert np.allclose([s.t for s in samples], [300.0, 300.01, 300.02, 300.04, 300.05])
    assert (drv.stats.jumps, drv.stats.gaps, drv.stats.missed) == (1, 0, 0)


def test_a_half_frame_times_out_and_the_next_requests_are_answered() -> None:
    emu = configured("mti-300")
    sends = {0.3: bytes.fromhex("FAFF30")}  # a header whose length byte never comes
    after = 0.3 + HALF_FRAME_TIMEOUT + 0.01
    sends.update({after + 0.01 * i: xbus.encode(Mid.GOTO_CONFIG) for i in range(51)})
    got = run(emu, 0.2, after + 0.6, sends)
    assert [m.mid for _, m in got] == [Mid.GOTO_CONFIG_ACK] * 51
    assert emu.rx.stats.other == {"timed_out": 1} and emu.rx.stats.dropped_bytes == 3


def test_a_frame_in_pieces_within_the_timeout_is_one_request() -> None:
    emu = configured("mti-300")
    frame = xbus.encode(Mid.GOTO_CONFIG)
    gap = HALF_FRAME_TIMEOUT * 0.9
    got = run(emu, 0.2, 0.3 + 3 * gap, {0.3: frame[:2], 0.3 + gap: frame[2:4], 0.3 + 2 * gap: frame[4:]})
    assert [m.mid for _, m in got] == [Mid.GOTO_CONFIG_ACK] and emu.rx.stats.dropped_bytes == 0
