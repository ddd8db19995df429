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


def stuffed_bits(bits: list[int]) -> int:
    """The reference: walk the bits, a complementary bit after every 5 equal ones (it starts the next run)."""
    stuff, run, last = 0, 0, -1
    for b in bits:
        run, last = (run + 1, b) if b == last else (1, b)
        if run == 5:
            stuff, last, run = stuff + 1, 1 - b, 1
    return len(bits) + stuff


def reference_bits(can_id: int, data: bytes, extended: bool) -> int:
    def field(value: int, n: int) -> list[int]:
        return [(value >> (n - 1 - i)) & 1 for i in range(n)]
    head = ([0, *field(can_id >> 18, 11), 1, 1, *field(can_id & 0x3FFFF, 18), 0, 0, 0] if extended
            else [0, *field(can_id, 11), 0, 0, 0])
    bits = head + field(len(data), 4) + [b for byte in data for b in field(byte, 8)]
    return stuffed_bits(bits + field(crc15(bits), 15)) + 13


@given(st.booleans(), st.integers(0, 0x1FFFFFFF),
       st.lists(st.sampled_from([0x00, 0xFF, 0x0F, 0xF0, 0x55]) | st.integers(0, 255), max_size=8))
def test_frame_bits_is_the_bit_by_bit_count(extended: bool, can_id: int, data: list[int]) -> None:
    """The table CRC and the run-length stuffing (wire.py) against the frame built and stuffed bit by bit;
    runs of equal bytes make long runs of equal bits."""
    can_id &= 0x1FFFFFFF if extended else 0x7FF
    frame = bytes(data)
    assert frame_bits.__wrapped__(can_id, frame, extended) == reference_bits(can_id, frame, extended)
