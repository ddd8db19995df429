"""The project's ONI reader and 16z codecs, without the library: golden bytes, round trips, bad input."""

from __future__ import annotations

import struct
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from core.protocols import oni

FIXTURE = Path(__file__).parent / "data" / "kinect-320x240-3frames.oni"  # made by the real Recorder

# 16z golden vectors worked out from the codec's definition (XnStreamCompression): first value LE, then
# nibble pairs of (previous - next + 6), 0x0D padding, 0xE<k> = 2k repeats, 0xFF escapes.
GOLDEN_16Z = [
    ([1000], "e803"),
    ([1000, 1000, 1000], "e803e1"),  # two diffs of 0 (0x66) are a run of one pair
    ([1000] * 5, "e803e2"),  # four repeats: a run of two pairs
    ([1000, 999, 1001], "e80374"),  # diff +1 -> 7, diff -2 -> 4
    ([1000, 1000], "e8036d"),  # an odd diff left: padded with 0xD
    ([10, 60], "0a00ff8e"),  # |diff| 50 <= 63: escape, 192 + (10 - 60)
    ([10, 5000], "0a00ff1388"),  # a large step: escape, the new value big-endian
    ([10, 11, 5000], "0a005f1388"),  # a nibble then an escape in the low nibble
]


@pytest.mark.parametrize("values,hexes", GOLDEN_16Z)
def test_16z_golden_vectors(values: list[int], hexes: str) -> None:
    arr = np.array(values, dtype=np.uint16)
    assert oni.encode_16z(arr, table=False).hex() == hexes
    assert oni.decode_16z(bytes.fromhex(hexes), table=False).tolist() == values


def test_16zt_golden_vector() -> None:
    # table (3 values: 0, 800, 1200), first index 2, then diffs of index: 2->0 (+2 -> 8), 0->1 (-1 -> 5)
    payload = bytes.fromhex("0300" "0000" "2003" "b004" "0200" "85")
    assert oni.decode_16z(payload, table=True).tolist() == [1200, 0, 800]
    assert oni.encode_16z(np.array([1200, 0, 800], dtype=np.uint16), table=True) == payload


def test_the_library_encoder_garbles_a_run_followed_by_one_change_at_the_end() -> None:
    """The library's encoder flushes a pending half byte before a pending run at the end of a frame, so
    the run repeats the last value instead of the one before it. Our encoder writes what the library
    writes (checked against real recordings in test_kinect_oni.py), so the quirk shows here too."""
    frame = np.array([5, 5, 5, 5, 5, 6], dtype=np.uint16)
    payload = oni.encode_16z(frame, table=False)
    assert payload.hex() == "05005de2"
    assert oni.decode_16z(payload, table=False).tolist() == [5, 6, 6, 6, 6, 6]


@given(arrays(np.uint16, st.integers(1, 400), elements=st.integers(0, 9999) | st.sampled_from([0, 1000])),
       st.booleans())
def test_16z_round_trip_when_the_frame_ends_in_two_equal_values(depth: np.ndarray, table: bool) -> None:
    depth = np.append(depth, [depth[-1], depth[-1]]).astype(np.uint16)
    assert np.array_equal(oni.decode_16z(oni.encode_16z(depth, table=table), table=table), depth)


@given(st.binary(max_size=200), st.booleans())
def test_16z_garbage_is_an_oni_error_or_some_values(data: bytes, table: bool) -> None:
    try:
        out = oni.decode_16z(data, table=table)
    except oni.OniError:
        return
    assert out.dtype == np.uint16


def test_the_fixture_reads_as_three_320x240_frames() -> None:
    data = FIXTURE.read_bytes()
    assert oni.header(data)[0] == (1, 0, 1, 0)
    (node,) = oni.nodes(data).values()
    assert (node.name, node.node_type, node.codec, node.num_frames) == ("Depth", 2, "16zT", 3)
    assert node.properties["xnDeviceMaxDepth"] == 10000 and node.properties["oniPixelFormat"] == 100
    assert struct.unpack("<3I", node.properties["xnMapOutputMode"]) == (320, 240, 30)
    frames = list(oni.read_frames(FIXTURE))
    assert [(f.index, f.width, f.height, f.depth.shape) for f in frames] == [
        (k, 320, 240, (240, 320)) for k in (1, 2, 3)]
    assert [f.timestamp_us for f in frames] == [0, 33334, 66667]  # rebased by the Recorder
    assert all((f.depth < 10000).all() and (f.depth[:, -4:] == 0).all() for f in frames)
    table = oni.seek_table(data, node)
    assert len(table) == 4 and table[0] == oni.SeekEntry(0, 0, 0)
    new_data = [r for r in oni.records(data) if r.type == oni.NEW_DATA]
    assert [e.file_pos for e in table[1:]] == [r.offset for r in new_data]
    assert oni.end_offset(data) == len(data)  # the Recorder's padding was cut off


def test_a_truncated_file_is_a_clear_error() -> None:
    data = FIXTURE.read_bytes()
    with pytest.raises(oni.OniError, match="past the file's end"):
        list(oni.decode_frames(data[:5000]))
    with pytest.raises(oni.OniError, match="not an ONI file"):
        oni.header(b"NI11" + data[4:])
    with pytest.raises(oni.OniError, match="too short"):
        oni.header(b"NI")


@settings(max_examples=40, deadline=None)  # each example decodes the whole fixture
@given(st.integers(24, 4000), st.binary(min_size=1, max_size=8))
def test_corrupted_files_raise_oni_errors_only(pos: int, junk: bytes) -> None:
    data = bytearray(FIXTURE.read_bytes())
    data[pos:pos + len(junk)] = junk
    try:
        for _ in oni.decode_frames(bytes(data)):
            pass
    except oni.OniError:
        pass


def test_16z_runs_stop_at_the_modes_pixel_count_before_they_cost_memory() -> None:
    payload = b"\x00\x00" + b"\xfe" * (1 << 20)  # each run byte repeats the value 60 times: 62.9 M values
    tracemalloc.start()
    try:
        with pytest.raises(oni.OniError, match="more than the mode's 76800 pixels"):
            oni.decode_depth("16zP", payload, 320 * 240)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 8 << 20  # bytes
