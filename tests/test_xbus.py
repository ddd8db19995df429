"""Xbus codec: golden frames from the manuals, round trips and garbage-in properties."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st

from core.protocols import xbus
from core.protocols import xbus_mtdata as mtdata
from core.protocols import xbus_mtdata2 as mtdata2
from core.protocols.xbus import Mid
from core.protocols.xbus_mtdata2 import DataId, Fmt

# Frames printed in Xsens' low-level communication manual (and checked by summing to 0 mod 256).
GOLDEN = [
    (Mid.REQ_DID, "FA FF 00 00 01"),
    (Mid.BAUDRATE, "FA FF 18 00 E9"),
    (Mid.GOTO_CONFIG, "FA FF 30 00 D1"),
    (Mid.GOTO_MEASUREMENT, "FA FF 10 00 F1"),
    (Mid.WAKEUP_ACK, "FA FF 3F 00 C2"),
    (Mid.RESET, "FA FF 40 00 C1"),
]


@pytest.mark.parametrize(("mid", "frame"), GOLDEN)
def test_golden_frames(mid: Mid, frame: str) -> None:
    raw = bytes.fromhex(frame)
    assert xbus.encode(mid) == raw
    d = xbus.XbusDecoder()
    assert d.feed(raw) == [xbus.Message(mid)]


def test_golden_error_and_extended_length() -> None:
    assert xbus.encode_error(xbus.ErrorCode.INVALID_MESSAGE) == bytes.fromhex("FA FF 42 01 04 BA")
    data = bytes(300)
    frame = xbus.encode(Mid.MTDATA2, data)
    assert frame[:6] == bytes.fromhex("FA FF 36 FF 01 2C")  # LEN 0xFF, then 300 big-endian
    assert len(frame) == 6 + 300 + 1 and sum(frame[1:]) % 256 == 0
    assert xbus.XbusDecoder().feed(frame) == [xbus.Message(Mid.MTDATA2, data)]


def test_golden_mtdata2_items() -> None:
    """Item bytes written out by hand from the MTData2 format definitions (big-endian)."""
    assert mtdata2.encode_item(DataId.PACKET_COUNTER, 7) == bytes.fromhex("10 20 02 0007")
    assert mtdata2.encode_item(DataId.SAMPLE_TIME_FINE, 100) == bytes.fromhex("10 60 04 00000064")
    assert mtdata2.encode_item(DataId.QUATERNION, (1.0, 0.0, 0.0, 0.0)) == bytes.fromhex(
        "20 10 10 3F800000 00000000 00000000 00000000")
    # fp12.20: 1.0 -> 0x00100000; fp16.32: 4-byte fraction, then a signed 2-byte integer part
    temp = DataId.TEMPERATURE
    assert mtdata2.encode_item(temp | Fmt.FP1220, (1.0,)) == bytes.fromhex("08 11 04 00100000")
    assert mtdata2.encode_item(temp | Fmt.FP1632, (1.5,)) == bytes.fromhex("08 12 06 80000000 0001")
    assert mtdata2.encode_item(temp | Fmt.FP1632, (-0.5,)) == bytes.fromhex("08 12 06 80000000 FFFF")
    assert mtdata2.encode_item(temp | Fmt.FLOAT64, (1.0,)) == bytes.fromhex("08 13 08 3FF0000000000000")
    assert mtdata2.decode_mtdata2(bytes.fromhex("08 12 06 80000000 FFFF 10 20 02 0007")) == {
        0x0812: (-0.5,), 0x1020: 7}


def test_configuration_is_118_bytes_with_fields_at_the_documented_offsets() -> None:
    c = xbus.Configuration(0x03700456, 1152, 2, mtdata_length=55, output_mode=0x0806, output_settings=1)
    raw = xbus.encode_configuration(c)
    assert len(raw) == 118
    assert struct.unpack_from(">I", raw, 0)[0] == struct.unpack_from(">I", raw, 98)[0] == 0x03700456
    assert struct.unpack_from(">HH", raw, 4) == (1152, 2)
    assert struct.unpack_from(">H", raw, 96) == (1,)  # number of devices
    assert struct.unpack_from(">HHI", raw, 102) == (55, 0x0806, 1)  # MTData length, mode, settings
    assert xbus.decode_configuration(raw) == c
    with pytest.raises(xbus.XbusError):
        xbus.decode_configuration(raw[:-1])


def test_legacy_layout_sizes() -> None:
    """MT0100P: quaternion + sample counter (the default) is 18 bytes; acc/gyr/mag add 36, status 1."""
    assert mtdata.LegacyLayout(mtdata.OutputMode.ORIENTATION, 1).size == 18
    assert mtdata.LegacyLayout(0x0806, 1).size == 55
    matrix_no_mag = 1 | mtdata.OutputSettings.NO_MAG | mtdata.OutputSettings.MATRIX
    assert mtdata.LegacyLayout(0x0806, matrix_no_mag).size == 4 * 15 + 3
    with pytest.raises(xbus.XbusError):
        mtdata.LegacyLayout(0x4000, 1)  # raw mode is not implemented


# ---------------------------------------------------------------------------------------- properties

messages = st.builds(xbus.Message, st.integers(0, 255), st.binary(max_size=700))


@given(st.lists(messages, max_size=6), st.data())
def test_frames_survive_any_chunking(msgs: list[xbus.Message], data: st.DataObject) -> None:
    stream = b"".join(xbus.encode(m) for m in msgs)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=8)))
    d = xbus.XbusDecoder()
    got = []
    for a, b in zip([0, *cuts], [*cuts, len(stream)], strict=True):
        got += d.feed(stream[a:b])
    assert got == msgs
    assert d.stats.dropped_bytes == 0 and d.pending == 0 and d.stats.frames == len(msgs)


no_frame_start = st.binary(max_size=300).filter(lambda g: b"\xfa\xff" not in g and not g.endswith(b"\xfa"))


@given(st.lists(st.tuples(no_frame_start, messages), max_size=5))
def test_garbage_between_frames_is_dropped_and_counted(parts: list[tuple[bytes, xbus.Message]]) -> None:
    stream = b"".join(g + xbus.encode(m) for g, m in parts)
    d = xbus.XbusDecoder()
    assert d.feed(stream) == [m for _, m in parts]
    assert d.stats.dropped_bytes == sum(len(g) for g, _ in parts)


clean_payload = st.binary(min_size=1, max_size=200).map(lambda b: b.replace(b"\xfa", b"\x00"))


@given(st.lists(clean_payload, min_size=1, max_size=5), st.data())
def test_a_corrupted_frame_is_counted_and_the_others_survive(payloads: list[bytes],
                                                             data: st.DataObject) -> None:
    msgs = [xbus.Message(Mid.MTDATA2, p) for p in payloads]
    frames = [bytearray(xbus.encode(m)) for m in msgs]
    i = data.draw(st.integers(0, len(frames) - 1))
    j = data.draw(st.integers(4, len(frames[i]) - 2))  # a data byte: the length stays right
    frames[i][j] ^= data.draw(st.integers(1, 255).filter(lambda x: frames[i][j] ^ x != 0xFA))
    # a good frame last: a checksum of 0xFA at the stream's end could still start a frame, and is only
    # dropped once the next byte shows it does not (hypothesis found one)
    last = xbus.Message(Mid.MTDATA2, b"\x01")
    d = xbus.XbusDecoder()
    assert d.feed(b"".join(frames) + xbus.encode(last)) == msgs[:i] + msgs[i + 1:] + [last]
    assert d.stats.bad_checksum == 1
    assert d.stats.dropped_bytes == len(frames[i])


@given(st.binary(max_size=2000))
def test_decoder_accounts_for_every_byte_of_anything(junk: bytes) -> None:
    d = xbus.XbusDecoder()
    frames = d.feed(junk)
    used = sum(len(xbus.encode(m)) for m in frames)
    assert used + d.stats.dropped_bytes + d.pending == len(junk)


reals = st.floats(-1000, 1000, allow_nan=False)
REAL_IDS = [DataId.QUATERNION, DataId.ACCELERATION, DataId.ROTATION_MATRIX, DataId.TEMPERATURE,
            DataId.DELTA_Q]
TOLERANCE = {Fmt.FLOAT32: 1e-4, Fmt.FP1220: 2.0 ** -20, Fmt.FP1632: 2.0 ** -32, Fmt.FLOAT64: 0.0}


@given(st.sampled_from(REAL_IDS), st.sampled_from(list(Fmt)), st.sampled_from(list(mtdata2.Frame)), st.data())
def test_real_items_round_trip_in_every_number_format(base: DataId, fmt: Fmt, frame: mtdata2.Frame,
                                                      data: st.DataObject) -> None:
    n = mtdata2.REAL_COUNT[base]
    values = tuple(data.draw(st.lists(reals, min_size=n, max_size=n)))
    xdi = base | fmt | frame
    got = mtdata2.decode_mtdata2(mtdata2.encode_mtdata2([(xdi, values), (DataId.PACKET_COUNTER, 65535)]))
    assert list(got) == [xdi, DataId.PACKET_COUNTER] and got[DataId.PACKET_COUNTER] == 65535
    decoded = got[xdi]
    assert isinstance(decoded, tuple)
    for a, b in zip(decoded, values, strict=True):
        assert math.isclose(a, b, rel_tol=TOLERANCE[fmt], abs_tol=TOLERANCE[fmt])
    assert mtdata2.find(got, base) == (xdi, decoded)


@given(st.binary(max_size=200))
def test_mtdata2_decoder_either_parses_or_says_why(junk: bytes) -> None:
    try:
        items = mtdata2.decode_mtdata2(junk)
    except xbus.XbusError:
        return
    assert mtdata2.encode_mtdata2(items.items()) == junk


legacy_settings = st.builds(lambda ts, o, dis, f: ts | o | dis | f, st.sampled_from([0, 1]),
                            st.sampled_from([0, 4, 8]), st.sampled_from([0, 0x10, 0x20, 0x40, 0x70, 0xC00]),
                            st.sampled_from([0, 0x100]))


@given(st.integers(0, 31).map(lambda m: sum(b for i, b in enumerate((1, 2, 4, 8, 0x800)) if m >> i & 1)),
       legacy_settings, st.integers(0, 65535), st.data())
def test_legacy_mtdata_round_trip(mode: int, settings: int, counter: int, data: st.DataObject) -> None:
    layout = mtdata.LegacyLayout(mode, settings)
    vec = st.tuples(reals, reals, reals)
    sample = mtdata.LegacySample(data.draw(reals), data.draw(vec), data.draw(vec), data.draw(vec),
                               tuple(data.draw(st.lists(reals, min_size=layout.orientation_count,
                                                        max_size=layout.orientation_count))),
                               (data.draw(st.integers(0, 65535)), data.draw(st.integers(0, 65535))),
                               data.draw(st.integers(0, 255)), counter)
    raw = mtdata.encode_mtdata(layout, sample)
    assert len(raw) == layout.size
    back = mtdata.decode_mtdata(layout, raw)
    assert mtdata.encode_mtdata(layout, back) == raw  # float32/fp12.20 rounding happens once
    assert (back.sample_counter == counter) == bool(settings & 1)
    with pytest.raises(xbus.XbusError):
        mtdata.decode_mtdata(layout, raw + b"\0")


@given(st.lists(st.tuples(st.integers(0, 0xFFFF), st.integers(0, 0xFFFF)), max_size=32))
def test_output_configuration_round_trip(config: list[tuple[int, int]]) -> None:
    assert xbus.decode_output_configuration(xbus.encode_output_configuration(config)) == config


def test_a_false_extended_length_does_not_hold_good_frames_back() -> None:
    good = xbus.encode(Mid.MTDATA, bytes(range(55)))
    d = xbus.XbusDecoder()
    assert d.feed(bytes.fromhex("FAFF32FF1FF9")) == []  # noise that reads as an 8185-byte frame's header
    for _ in range(200):  # each good frame comes out as soon as it is in
        assert d.feed(good) == [xbus.Message(Mid.MTDATA, bytes(range(55)))]
    assert d.stats.other == {"false_header": 1} and d.stats.dropped_bytes == 6 and d.pending == 0


def test_a_real_long_frame_arriving_slowly_is_still_decoded() -> None:
    msg = xbus.Message(Mid.MTDATA2, bytes(range(256)) * 30)  # extended length, 7687 bytes
    wire = xbus.encode(msg)
    d = xbus.XbusDecoder()
    got = [m for i in range(0, len(wire), 61) for m in d.feed(wire[i:i + 61])]
    assert got == [msg] and d.stats.dropped_bytes == 0
