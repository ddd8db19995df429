"""Wire time of classical CAN frames: exact stuffing against hand-derived frames and the known bounds."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from hil.canbus.wire import crc15, frame_bits, wire_time


def test_all_dominant_frame() -> None:
    # ID 0, DLC 0: SOF..CRC are 34 dominant bits (the CRC of zeros is 0), one stuff bit per 5: 40 bits,
    # then CRC delimiter, ACK slot + delimiter, EOF (7), intermission (3): 53
    assert crc15([0] * 19) == 0
    assert frame_bits(0x000, b"") == 53
    assert wire_time(0x000, b"", 1_000_000) == 53e-6


def test_alternating_frame_has_few_stuff_bits() -> None:
    unstuffed = 1 + 11 + 3 + 4 + 64 + 15 + 13
    assert unstuffed == 111
    assert 111 <= frame_bits(0x555, b"\x55" * 8) <= 113


@given(st.integers(0, 0x7FF), st.binary(max_size=8))
def test_standard_frame_within_bounds(can_id: int, data: bytes) -> None:
    n = 8 * len(data)
    unstuffed = 47 + n
    assert unstuffed <= frame_bits(can_id, data) <= unstuffed + (34 + n - 1) // 4


@given(st.integers(0, 0x1FFFFFFF), st.binary(max_size=8))
def test_extended_frame_within_bounds(can_id: int, data: bytes) -> None:
    n = 8 * len(data)
    unstuffed = 67 + n
    assert unstuffed <= frame_bits(can_id, data, extended=True) <= unstuffed + (54 + n - 1) // 4
