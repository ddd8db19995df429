"""Capture-board protocol v1: golden bytes, round trips, garbage in; the MAE2 decode formula."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from core.drivers.encoder_board import position_from_pwm
from core.protocols import encoder_board as eb
from firmware_emulators.mae2 import pwm_times


def test_crc_is_ccitt_false() -> None:
    assert eb.crc16(b"123456789") == 0x29B1  # the catalogued check value of CRC-16/CCITT-FALSE


def test_golden_frames_from_the_protocol_document() -> None:
    assert eb.encode_identify() == bytes.fromhex("A5 5A 01 10 00 DF F8")
    assert eb.encode_set_rate(250) == bytes.fromhex("A5 5A 01 11 02 FA 00 24 44")
    ok = eb.Reply(eb.Type.SET_RATE, eb.Status.OK)
    assert eb.encode_reply(ok) == bytes.fromhex("A5 5A 01 03 02 11 00 A3 7E")
    sample = eb.Sample(0x0102, 0x0A0B0C0D, eb.Button.TRIM, 0x31, 0x81, (1, 2, 3, 4, 5, 6, 7, 8),
                       (0x1000,) * 8, (0, 1, 2, 3, 4, 5, 6, 255))
    raw = eb.encode_sample(sample)
    assert len(raw) == 56 == eb.frame_bytes(eb.SAMPLE_SIZE)
    assert raw[:14] == bytes.fromhex("A5 5A 01 01 31 0201 0D0C0B0A 02 31 81")
    assert raw[14:18] == bytes.fromhex("0100 0010")  # channel 0: t_on, t_off little-endian
    assert raw[46:54] == bytes((0, 1, 2, 3, 4, 5, 6, 255))
    assert eb.decode_sample(eb.FrameDecoder().feed(raw)[0].payload) == sample


def test_bandwidth_budget() -> None:
    """56-byte frames at 250 Hz on 460800 baud 8N1: 30 % of the line; 500 Hz (the maximum) 61 %."""
    assert eb.line_load(250) == pytest.approx(0.3038, abs=1e-4)
    assert eb.line_load(max(eb.RATE_RANGE)) < 0.65


def test_a_version_1_reader_ignores_fields_added_later() -> None:
    sample = eb.Sample(1, 2, 0, 0, 0xFF, (10,) * 8, (20,) * 8, (3,) * 8)
    frame = eb.FrameDecoder().feed(eb.encode_sample(sample)[:-2])  # CRC cut: nothing
    assert frame == []
    longer = eb.encode_frame(eb.Type.SAMPLE, eb.encode_sample(sample)[5:-2] + b"\x99\x98")
    assert eb.decode_sample(eb.FrameDecoder().feed(longer)[0].payload) == sample
    with pytest.raises(eb.ProtocolError):
        eb.decode_sample(b"\0" * (eb.SAMPLE_SIZE - 1))


u16 = st.integers(0, 0xFFFF)
samples = st.builds(eb.Sample, u16, st.integers(0, 0xFFFFFFFF), st.integers(0, 3), st.integers(0, 255),
                    st.integers(0, 255), st.tuples(*[u16] * 8), st.tuples(*[u16] * 8),
                    st.tuples(*[st.integers(0, 255)] * 8))


@given(samples)
def test_sample_round_trip(s: eb.Sample) -> None:
    frames = eb.FrameDecoder().feed(eb.encode_sample(s))
    assert [eb.decode_sample(f.payload) for f in frames] == [s]


@given(st.lists(samples, min_size=1, max_size=6),
       st.lists(st.binary(max_size=80), min_size=7, max_size=7), st.data())
def test_garbage_between_frames_is_dropped_and_every_frame_found(frames: list[eb.Sample],
                                                                 junk: list[bytes],
                                                                 data: st.DataObject) -> None:
    clean = [j.replace(b"\xa5", b"") for j in junk]  # no false sync: then nothing may be lost
    stream = b"".join(c + eb.encode_sample(s) for c, s in zip(clean, frames, strict=False)) + clean[-1]
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=6)))
    d = eb.FrameDecoder()
    got = []
    for a, b in zip([0, *cuts], [*cuts, len(stream)], strict=True):
        got += d.feed(stream[a:b])
    assert [eb.decode_sample(f.payload) for f in got] == frames
    assert d.stats.dropped_bytes == sum(len(c) for c in clean[:len(frames)]) + len(clean[-1])


@given(st.binary(max_size=1500))
def test_every_byte_of_anything_is_accounted_for(junk: bytes) -> None:
    d = eb.FrameDecoder()
    frames = d.feed(junk)
    framed = sum(eb.frame_bytes(len(f.payload)) for f in frames)
    assert framed + d.stats.dropped_bytes + d.pending == len(junk)


@given(st.lists(samples, min_size=2, max_size=5), st.data())
def test_a_flipped_bit_costs_one_frame(frames: list[eb.Sample], data: st.DataObject) -> None:
    raw = [bytearray(eb.encode_sample(s)) for s in frames]
    i = data.draw(st.integers(0, len(raw) - 1))
    j = data.draw(st.integers(5, len(raw[i]) - 1))  # payload or CRC: the length byte stays right
    raw[i][j] ^= 1 << data.draw(st.integers(0, 7))
    d = eb.FrameDecoder()
    got = [eb.decode_sample(f.payload) for f in d.feed(b"".join(raw))]
    assert d.stats.bad_checksum >= 1
    assert got == frames[:i] + frames[i + 1:]


# ------------------------------------------------------------------------------ MAE2 decode formula

def test_datasheet_examples() -> None:
    """AS5145 worked examples: 180 deg -> 2049/2049 us -> 2048; 4095/3 -> 4094; 4097/1 -> 4095."""
    assert position_from_pwm(2049, 2049) == 2048
    assert position_from_pwm(4095, 3) == 4094
    assert position_from_pwm(4097, 1) == 4095


@pytest.mark.parametrize("k", [0.9, 1.0, 1.1])
@pytest.mark.parametrize("p", [0, 1, 2, 2047, 2048, 4093, 4094, 4095])
@pytest.mark.parametrize("jitter", [-1, 0, 1])
def test_decode_is_exact_at_the_edges_for_any_oscillator_with_a_tick_of_jitter(k: float, p: int,
                                                                               jitter: int) -> None:
    t_on, t_off = pwm_times(p, k)
    ticks_on = round(t_on * eb.TIMER_HZ) + jitter
    ticks_off = round(t_off * eb.TIMER_HZ) - jitter
    assert position_from_pwm(ticks_on, ticks_off) == p


def test_the_4095_rule() -> None:
    """4095 is sent as t_on = 4097, t_off = 1 (ton = 4096 is never produced): duty 4097/4098."""
    assert pwm_times(4095, 1.0) == pytest.approx((4097e-6, 1e-6))
    assert pwm_times(4094, 1.0) == pytest.approx((4095e-6, 3e-6))
    with pytest.raises(ValueError):
        pwm_times(4096, 1.0)


@given(st.integers(0, 4095), st.floats(0.9, 1.1))
def test_encode_decode_property(p: int, k: float) -> None:
    t_on, t_off = pwm_times(p, k)
    assert (t_on + t_off) * k == pytest.approx(4098e-6)  # the period scales with the oscillator only
    assert position_from_pwm(round(t_on * eb.TIMER_HZ), round(t_off * eb.TIMER_HZ)) == p


def test_a_false_length_does_not_hold_good_frames_back() -> None:
    good = eb.encode_identify()
    d = eb.FrameDecoder()
    assert d.feed(b"\xa5\x5a\x01\x10\xfe") == []  # noise that reads as the header of a 254-byte payload
    for _ in range(40):
        assert d.feed(good) == [eb.Frame(eb.VERSION, eb.Type.IDENTIFY, b"")]
    assert d.stats.other == {"false_header": 1} and d.stats.dropped_bytes == 5 and d.pending == 0
