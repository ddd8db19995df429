"""Faults on a serial line, between a device's UART and the host's: what the host receives instead of
what the device sent. Pure: bytes in, bytes out, randomness from the generator it is given.

- noise: each byte has one bit flipped with probability `p` (electrical noise on the line);
- loss: each byte is lost with probability `p` (an overrun in the host's UART);
- baud: the host samples at `ratio` times the device's baud rate (a misconfigured port), modelled bit by
  bit as a UART receiver does: it waits for a start bit's falling edge, samples each of 8 data bits and
  the stop bit at their centres on its own clock, and drops a byte whose stop bit is not 1 (a framing
  error), so the bytes it makes up depend on the whole stream as they do on a real line;
- unplug: nothing arrives;
- drop / corrupt: a whole emission (one frame, packet or reply of the device) lost, or one bit of it
  flipped, with probability `p` each (a checksum or CRC error the host must find).
"""

from __future__ import annotations

import numpy as np

from hil.faults.kind import FaultKind, Param

IDLE_BITS = 2  # the line idles (1) this many bit times between the device's bytes (8N1 at full rate)


def noise(data: bytes, p: float, rng: np.random.Generator) -> bytes:
    if not data or p <= 0.0:
        return data
    a = np.frombuffer(data, dtype=np.uint8).copy()
    hit = rng.random(a.size) < p
    a[hit] ^= (1 << rng.integers(0, 8, int(hit.sum()))).astype(np.uint8)
    return a.tobytes()


def loss(data: bytes, p: float, rng: np.random.Generator) -> bytes:
    if not data or p <= 0.0:
        return data
    a = np.frombuffer(data, dtype=np.uint8)
    return a[rng.random(a.size) >= p].tobytes()


def drop(data: bytes, p: float, rng: np.random.Generator) -> bytes:
    return b"" if data and rng.random() < p else data


def corrupt(data: bytes, p: float, rng: np.random.Generator) -> bytes:
    if not data or rng.random() >= p:
        return data
    a = bytearray(data)
    i = int(rng.integers(0, len(a)))
    a[i] ^= 1 << int(rng.integers(0, 8))
    return bytes(a)


def line_bits(data: bytes) -> np.ndarray:
    """The line's level per device bit time: 8N1 frames (start 0, data LSB first, stop 1), idle 1 between."""
    a = np.frombuffer(data, dtype=np.uint8)
    bits = (a[:, None] >> np.arange(8)) & 1
    frames = np.concatenate([np.zeros((a.size, 1), np.uint8), bits.astype(np.uint8),
                             np.ones((a.size, 1 + IDLE_BITS), np.uint8)], axis=1)
    return np.concatenate([np.ones(IDLE_BITS, np.uint8), frames.ravel()])


def baud(data: bytes, ratio: float) -> bytes:
    """What a receiver at `ratio` x the sender's baud rate reads from `data` (ratio 1: `data` itself)."""
    if not data:
        return data
    level = line_bits(data)
    n = level.size
    step = 1.0 / ratio  # one host bit time, in device bit times
    out = bytearray()

    def at(start: float, k: float) -> int:  # the level k host bit times after `start`
        j = int(start + k * step)
        return int(level[j]) if j < n else 1

    t = 0.0
    while t < n:
        if level[int(t)] == 1 or at(t, 0.5) != 0:  # idle, or a glitch: look again 1/16 bit later
            t += step / 16.0
            continue
        byte = sum(at(t, 1.5 + b) << b for b in range(8))
        if at(t, 9.5) == 1:  # else a framing error: the byte is dropped
            out.append(byte)
        t += 9.5 * step  # the receiver re-arms in the middle of the stop bit
    return bytes(out)


def kinds(serial_devices: tuple[str, ...]) -> list[FaultKind]:
    """The line faults, each on any of the serial devices (the first is the default target)."""
    p = Param("p", 0.01, 0.0, 1.0, help="probability per byte")
    return [
        FaultKind("serial.noise", "one bit flipped in a byte, with probability p", serial_devices,
                  (p,), needs_duration=True),
        FaultKind("serial.loss", "bytes lost, each with probability p", serial_devices,
                  (Param("p", 0.05, 0.0, 1.0, help="probability per byte"),), needs_duration=True),
        FaultKind("serial.baud", "the host reads at ratio x the device's baud rate", serial_devices,
                  (Param("ratio", 2.0, 0.1, 10.0),), needs_duration=True),
        FaultKind("serial.unplug", "the cable pulled: nothing arrives", serial_devices, needs_duration=True),
        FaultKind("serial.drop", "whole frames lost, each with probability p", serial_devices,
                  (Param("p", 0.1, 0.0, 1.0, help="probability per frame"),), needs_duration=True),
        FaultKind("serial.corrupt", "one bit flipped in a frame, each with probability p", serial_devices,
                  (Param("p", 0.1, 0.0, 1.0, help="probability per frame"),), needs_duration=True),
    ]
