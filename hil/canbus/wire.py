"""Wire time of a classical CAN 2.0 data frame: its exact bit count, stuff bits included.

The hub stamps each frame with the time it occupies the bus, so bus load and arbitration order are
those of a real bus at the configured bitrate.
"""

from __future__ import annotations

import functools
import re

CRC15_POLY = 0x4599


def crc15(bits: list[int]) -> int:
    crc = 0
    for b in bits:
        nxt = b ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if nxt:
            crc ^= CRC15_POLY
    return crc


def _bits(value: int, n: int) -> list[int]:
    return [(value >> (n - 1 - i)) & 1 for i in range(n)]


# crc15 of each byte, 8 bits at a time: a frame's CRC is taken a byte per step (Sarwate's table method)
_CRC_TABLE = tuple(crc15(_bits(i, 8)) for i in range(256))
_RUNS = re.compile("0+|1+")


def _crc15_of(value: int, n: int) -> int:
    """crc15 of the n bits of `value`, most significant first: the first n % 8 bits one at a time, then
    the table a byte at a time."""
    head = n % 8
    crc = crc15(_bits(value >> (n - head), head)) if head else 0
    for shift in range(n - head - 8, -1, -8):
        crc = ((crc << 8) & 0x7FFF) ^ _CRC_TABLE[((crc >> 7) ^ (value >> shift)) & 0xFF]
    return crc


@functools.lru_cache(maxsize=4096)  # CANopen traffic repeats (SYNC, heartbeats, steady PDOs)
def frame_bits(can_id: int, data: bytes, extended: bool = False) -> int:
    """Bits on the wire from SOF to the end of the 3-bit intermission, stuff bits included."""
    dlc = len(data)
    if extended:  # SOF, base ID, SRR, IDE, extended ID, RTR, r1, r0
        head, n = ((can_id >> 18) << 2 | 0b11) << 18 | (can_id & 0x3FFFF), 1 + 11 + 2 + 18 + 3
    else:  # SOF, ID, RTR, IDE, r0
        head, n = can_id, 1 + 11 + 3
    head <<= 3
    n += 4 + 8 * dlc
    value = (head << 4 | dlc) << 8 * dlc | int.from_bytes(data, "big")
    bits = f"{value:0{n}b}{_crc15_of(value, n):015b}"
    # After 5 equal bits a complementary one is inserted: a run of e equal bits carries e // 5 of them,
    # and one inserted at its very end is equal to the next run's bits, so it counts in that run.
    stuff = carry = 0
    for run in _RUNS.findall(bits):
        e = len(run) + carry
        stuff += e // 5
        carry = 1 if e % 5 == 0 else 0
    # CRC delimiter, ACK slot, ACK delimiter, 7-bit EOF, 3-bit intermission are never stuffed
    return n + 15 + stuff + 1 + 1 + 1 + 7 + 3


def wire_time(can_id: int, data: bytes, bitrate: int, extended: bool = False) -> float:
    """Seconds the frame occupies a bus running at `bitrate` bit/s."""
    return frame_bits(can_id, data, extended) / bitrate


def arbitration_key(can_id: int, extended: bool) -> tuple[int, int, int]:
    """Orders frames as arbitration does: the arbitration field's bits, dominant (0) winning. The 11 base
    bits first; at equal base bits a standard data frame's dominant RTR/IDE beats an extended frame's
    recessive SRR/IDE; then the extended frame's 18 further bits."""
    if extended:
        return can_id >> 18, 1, can_id & 0x3FFFF
    return can_id, 0, 0
