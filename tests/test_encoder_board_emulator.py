"""The capture board and its MAE2s stepped in lockstep, read by the core's driver through feed()."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
import serial

from core.description import load
from core.drivers.encoder_board import BoardError, EncoderBoardDriver, EncoderSample, raw_angle
from core.drivers.serialport import open_port
from core.protocols import encoder_board as eb
from firmware_emulators.encoder_board import EncoderBoard, EncoderBoardTruth
from firmware_emulators.mae2 import ACCURACY, TRANSITION_NOISE
from firmware_emulators.rx_timeout import HALF_FRAME_TIMEOUT
from hil.ports.pty import PtyPort
from hil.realtime import run_serial_realtime

JOINTS = load().linkage.joints
DT = 0.0005


def run(board: EncoderBoard, t0: float, t1: float, truth=None, sends: dict[float, bytes] | None = None
        ) -> list[tuple[float, eb.Frame]]:
    sends = dict(sends or {})
    out, dec = [], eb.FrameDecoder()
    for i in range(1, round((t1 - t0) / DT) + 1):
        t = t0 + i * DT
        if truth is not None:
            board.set_truth(truth(t))
        rx = b"".join(sends.pop(k) for k in sorted(sends) if k <= t)
        for e in board.step(t, rx):
            out += [(e.t, f) for f in dec.feed(e.data)]
    assert dec.stats.dropped_bytes == 0
    return out


def driver() -> EncoderBoardDriver:
    return EncoderBoardDriver(serial.serial_for_url("loop://", timeout=0.01), JOINTS)


def read(board: EncoderBoard, t0: float, t1: float, truth=None
         ) -> tuple[EncoderBoardDriver, list[EncoderSample]]:
    drv = driver()
    frames = run(board, t0, t1, truth)
    return drv, drv.feed(b"".join(eb.encode_frame(f.type, f.payload) for _, f in frames))


def still(angles: list[float], start: bool = False, trim: bool = False):
    return lambda t: EncoderBoardTruth(tuple(angles), start, trim)


@pytest.mark.parametrize("ppm", [0.0, -80.0])
def test_frames_at_250_hz_in_board_time(ppm: float) -> None:
    board = EncoderBoard(seed=1, clock_ppm=ppm)
    frames = run(board, 0.0, 1.001)
    samples = [eb.decode_sample(f.payload) for _, f in frames]
    assert len(samples) == 250
    assert set(np.diff([s.timestamp_us for s in samples])) == {4000}
    assert set(np.diff([s.seq for s in samples])) == {1}
    slope = np.polyfit([t for t, _ in frames], [s.timestamp_us for s in samples], 1)[0]
    assert slope == pytest.approx(1e6 * (1 + ppm * 1e-6), rel=2e-6)


def test_identify_set_rate_and_refusals() -> None:
    board = EncoderBoard(seed=2)
    sends = {0.0101: eb.encode_identify(), 0.0201: eb.encode_set_rate(5),
             0.0301: eb.encode_frame(eb.Type.SET_RATE, b"\x01"), 0.0401: eb.encode_frame(0x55),
             0.0501: eb.encode_frame(eb.Type.IDENTIFY, version=2), 0.0601: eb.encode_set_rate(500)}
    frames = run(board, 0.0, 1.0611, sends=sends)
    answers = [f for _, f in frames if f.type != eb.Type.SAMPLE]
    ident = eb.decode_identity(answers[0].payload)
    assert ident == eb.Identity(1, (1, 0, 0), board.serial, 8, 10_000_000, 250, 460800)
    assert [eb.decode_reply(f.payload) for f in answers[1:]] == [
        eb.Reply(eb.Type.SET_RATE, eb.Status.BAD_PARAMETER), eb.Reply(eb.Type.SET_RATE, eb.Status.BAD_LENGTH),
        eb.Reply(0x55, eb.Status.UNKNOWN_COMMAND), eb.Reply(eb.Type.SET_RATE, eb.Status.OK)]
    after = [t for t, f in frames if f.type == eb.Type.SAMPLE and t > 0.0601]
    assert len(after) == 500 and np.allclose(np.diff(after), 0.002)


def test_each_encoder_has_its_own_oscillator_and_phase() -> None:
    board = EncoderBoard(seed=3)
    ks = [e.k for e in board.encoders]
    assert min(ks) >= 0.9 and max(ks) <= 1.1 and len(set(ks)) == 8
    _, samples = read(board, 0.0, 0.2, still([1.0] * 8))
    s = samples[-1]
    periods = [(a + b) for a, b in zip(*_pulses(board, 0.2), strict=True)]
    for k, period in zip(ks, periods, strict=True):
        # t_on and t_off are each rounded to a tick (+-0.5) and jittered by +-1 tick: +-3 in all
        assert period == pytest.approx(4098e-6 * eb.TIMER_HZ / k, abs=3)
    assert all(s.ok)


def _pulses(board: EncoderBoard, t: float) -> tuple[tuple[int, ...], tuple[int, ...]]:
    frame = eb.FrameDecoder().feed(board._sample(t))[0]
    s = eb.decode_sample(frame.payload)
    return s.t_on, s.t_off


def test_positions_match_the_shaft_within_the_datasheet_accuracy() -> None:
    rng = np.random.default_rng(5)
    board = EncoderBoard(seed=5)
    worst = 0.0
    for _ in range(20):
        angles = list(rng.uniform(0, 2 * math.pi, 8))
        t0 = board._epoch + board._n / board.rate
        _, samples = read(board, t0, t0 + 0.02, still(angles))
        for p, a in zip(samples[-1].position, angles, strict=True):
            assert p is not None
            worst = max(worst, abs(math.remainder(raw_angle(p) - a, 2 * math.pi)))
    assert worst <= ACCURACY + 4 * TRANSITION_NOISE + math.pi / 4096


def test_joint_angles_come_back_through_the_robot_description() -> None:
    thetas = [0.3, -1.2, 0.0, 2.0, -0.5, 1.0, -2.5, 0.7]
    raw = [j.raw_from_theta(th) for j, th in zip(JOINTS, thetas, strict=True)]
    _, samples = read(EncoderBoard(seed=6), 0.0, 0.1, still(raw))
    got = samples[-1].theta
    assert np.allclose(got, thetas, atol=ACCURACY + 4 * TRANSITION_NOISE + 2 * math.pi / 4096)


def test_a_cut_wire_goes_stale_then_invalid() -> None:
    board = EncoderBoard(seed=7)
    run(board, 0.0, 0.1, still([1.0] * 8))
    board.encoders[3].powered = False
    drv, samples = read(board, 0.1, 0.2, still([1.0] * 8))
    flags = [(s.stale[3], s.ok[3]) for s in samples]
    assert flags[0] == (False, True)
    assert (True, False) in flags  # older than 10 ms: stale
    assert flags[-1] == (False, False) and math.isnan(samples[-1].theta[3])  # over 25 ms: invalid
    assert samples[-1].position[3] is None and all(samples[-1].ok[i] for i in range(8) if i != 3)
    assert drv.stats.invalid[3] > 0 and drv.stats.stale[3] > 0


def test_button_presses_survive_short_presses_and_lost_frames() -> None:
    board = EncoderBoard(seed=8)
    frames = run(board, 0.0, 0.05, still([1.0] * 8))
    board.set_truth(EncoderBoardTruth((1.0,) * 8, start=True))  # pressed and released between frames
    board.set_truth(EncoderBoardTruth((1.0,) * 8))
    frames += run(board, 0.05, 0.1, still([1.0] * 8))
    frames += run(board, 0.1, 0.3, still([1.0] * 8, trim=True))
    frames += run(board, 0.3, 0.4, still([1.0] * 8))
    raw = [eb.encode_frame(f.type, f.payload) for _, f in frames]
    del raw[24:80]  # every frame from before the trim press (0.1 s) to after its release (0.3 s)
    drv = driver()
    samples = drv.feed(b"".join(raw))
    assert sum(s.start_presses for s in samples) == 1 and not any(s.start for s in samples)
    assert sum(s.trim_presses for s in samples) == 1
    assert drv.stats.gaps == 1 and drv.stats.missed == 56
    assert not any(s.trim for s in samples)  # the state was never seen pressed


def test_driver_survives_garbage_and_counts() -> None:
    board = EncoderBoard(seed=9)
    frames = [eb.encode_frame(f.type, f.payload) for _, f in run(board, 0.0, 0.2, still([2.0] * 8))]
    frames[10] = frames[10][:20] + bytes([frames[10][20] ^ 4]) + frames[10][21:]
    frames.insert(30, b"\xa5\x5a\x01\x01\xff" + b"\x00" * 40)  # a false header announcing 255 bytes
    frames.insert(20, eb.encode_frame(eb.Type.SAMPLE, b"\x00" * 10))  # envelope fine, contents short
    frames.insert(5, eb.encode_frame(eb.Type.SAMPLE, b"\x00" * 60, version=2))
    drv = driver()
    samples = drv.feed(b"".join(frames))
    assert len(samples) == 49
    assert drv.decoder.stats.bad_checksum >= 1 and drv.decoder.stats.dropped_bytes > 0
    assert drv.stats.malformed == 1 and drv.stats.unknown_version == 1
    assert drv.stats.gaps == 1 and drv.stats.missed == 1


def test_driver_reports_a_rate_the_board_refuses() -> None:
    stop = threading.Event()
    board = EncoderBoard(seed=10)
    with PtyPort() as port:
        runner = threading.Thread(target=run_serial_realtime, args=(board, port, still([1.0] * 8), stop))
        runner.start()
        drv = EncoderBoardDriver(open_port(port.slave_path, eb.BAUDRATE), JOINTS, rate_hz=600)
        try:
            with pytest.raises(BoardError, match="SET_RATE 600 Hz refused with status 2"):
                drv.configure()
        finally:
            stop.set()
            runner.join()
            drv.close()
    assert board.rate == 250


def test_driver_says_so_when_nothing_answers() -> None:
    with PtyPort() as port:
        drv = EncoderBoardDriver(open_port(port.slave_path, eb.BAUDRATE, timeout=0.01), JOINTS, idle_reads=3)
        with pytest.raises(BoardError, match="no answer"):
            drv.configure()
        drv.close()


def test_driver_unwraps_sequence_and_board_time() -> None:
    """The sequence wraps at 2^16 and the microsecond timestamp at 2^32 (71.6 min)."""
    def frame(i: int) -> bytes:
        return eb.encode_sample(eb.Sample((65534 + i) % 65536, (2 ** 32 - 6000 + 4000 * i) % 2 ** 32, 0, 0,
                                          0xFF, (2049,) * 8, (2049,) * 8, (10,) * 8))
    samples = driver().feed(b"".join(frame(i) for i in range(4)))
    assert [s.seq for s in samples] == [65534, 65535, 65536, 65537]
    assert np.allclose(np.diff([s.t for s in samples]), 0.004)
    assert all(p == 2048 for s in samples for p in s.position)


def test_a_board_that_restarts_keeps_the_time_line_going() -> None:
    """After a restart the sequence and the clock begin again at 0: not a wrap ahead."""
    def frame(seq: int, us: int) -> bytes:
        return eb.encode_sample(eb.Sample(seq, us, 0, 0, 0xFF, (2049,) * 8, (2049,) * 8, (10,) * 8))
    drv = driver()
    restart = b"".join(frame(i, 4000 * i) for i in range(3))  # the first refused until the next agrees
    samples = drv.feed(b"".join(frame(500 + i, 2_000_000 + 4000 * i) for i in range(3)) + restart)
    assert [s.seq for s in samples] == [500, 501, 502, 504, 505]
    assert np.allclose([s.t for s in samples], [2.0, 2.004, 2.008, 2.016, 2.020])
    assert (drv.stats.jumps, drv.stats.gaps, drv.stats.missed) == (1, 0, 0)


def test_a_half_frame_times_out_and_the_next_requests_are_answered() -> None:
    board = EncoderBoard(seed=3)
    sends = {0.0101: eb.encode_identify()[:4]}  # sync, version, type: the length never comes
    after = 0.0101 + HALF_FRAME_TIMEOUT + 0.01
    sends.update({after + 0.01 * i: eb.encode_identify() for i in range(24)})
    frames = run(board, 0.0, after + 0.3, sends=sends)
    assert [f.type for _, f in frames if f.type != eb.Type.SAMPLE] == [eb.Type.IDENTITY] * 24
    assert board.rx.stats.other == {"timed_out": 1} and board.rx.stats.dropped_bytes == 4
