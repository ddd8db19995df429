"""Wire time of a classical CAN 2.0 data frame: its exact bit count, stuff bits included.

The hub stamps each frame with the time it occupies the bus, so bus load and arbitration order are
those of a real bus at the configured bitrate.
"""

from __future__ import annotations

import functools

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


@functools.lru_cache(maxsize=4096)  # CANopen traffic repeats (SYNC, heartbeats, steady PDOs)
def frame_bits(can_id: int, data: bytes, extended: bool = False) -> int:
    """Bits on the wire from SOF to the end of the 3-bit intermission, stuff bits included."""
    dlc = len(data)
    if extended:
        # SOF, base ID, SRR, IDE, extended ID, RTR, r1, r0
        head = [0, *_bits(can_id >> 18, 11), 1, 1, *_bits(can_id & 0x3FFFF, 18), 0, 0, 0]
    else:
        head = [0, *_bits(can_id, 11), 0, 0, 0]  # SOF, ID, RTR, IDE, r0
    stuffed = head + _bits(dlc, 4) + [b for byte in data for b in _bits(byte, 8)]
    stuffed += _bits(crc15(stuffed), 15)
    stuff = 0
    run, last = 0, -1
    for b in stuffed:
        if b == last:
            run += 1
        else:
            run, last = 1, b
        if run == 5:  # a complementary bit is inserted, and it starts the next run
            stuff += 1
            last, run = 1 - b, 1
    # CRC delimiter, ACK slot, ACK delimiter, 7-bit EOF, 3-bit intermission are never stuffed
    return len(stuffed) + stuff + 1 + 1 + 1 + 7 + 3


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
