"""Serial line faults (hil/faults/serial_line.py): what the host receives instead of what was sent."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from hil.faults.serial_line import baud, corrupt, drop, line_bits, loss, noise

data = st.binary(max_size=300)
seeds = st.integers(0, 2**32 - 1)


@given(data)
def test_a_host_at_the_device_s_own_rate_reads_every_byte(d: bytes) -> None:
    assert baud(d, 1.0) == d
    assert baud(d, 1.02) == d  # a 2 % clock error is within what a UART's mid-bit sampling takes


@given(data, st.floats(0.1, 10.0))
def test_a_wrong_rate_never_reads_more_bytes_than_its_bit_times_allow(d: bytes, ratio: float) -> None:
    got = baud(d, ratio)
    # each byte the host reads takes 9.5 of its bit times of the line
    assert len(got) <= line_bits(d).size * ratio / 9.5 + 1
    assert baud(d, ratio) == got  # a line model: the same stream reads the same


def test_a_host_at_twice_the_rate_reads_garbage_not_the_message() -> None:
    msg = bytes(range(32, 96))
    got = baud(msg, 2.0)
    assert got and got != msg and msg not in got


@given(data, seeds)
def test_noise_flips_one_bit_in_the_bytes_it_hits(d: bytes, seed: int) -> None:
    got = noise(d, 0.3, np.random.default_rng(seed))
    assert len(got) == len(d)
    for a, b in zip(d, got, strict=True):
        assert bin(a ^ b).count("1") in (0, 1)
    assert noise(d, 0.0, np.random.default_rng(seed)) == d


@given(data, seeds)
def test_loss_keeps_the_order_of_what_it_keeps(d: bytes, seed: int) -> None:
    got = loss(d, 0.5, np.random.default_rng(seed))
    it = iter(d)
    assert all(any(b == a for a in it) for b in got)  # a subsequence of d
    assert loss(d, 1.0, np.random.default_rng(seed)) == b""
    assert loss(d, 0.0, np.random.default_rng(seed)) == d


def test_noise_and_loss_hit_about_p_of_the_bytes() -> None:
    d = bytes(100_000)
    rng = np.random.default_rng(1)
    assert abs(sum(b != 0 for b in noise(d, 0.01, rng)) - 1000) < 150
    assert abs(len(loss(d, 0.05, rng)) - 95_000) < 700


@given(st.binary(min_size=1, max_size=64), seeds)
def test_a_corrupted_frame_differs_in_exactly_one_bit(d: bytes, seed: int) -> None:
    got = corrupt(d, 1.0, np.random.default_rng(seed))
    assert len(got) == len(d) and sum(bin(a ^ b).count("1") for a, b in zip(d, got, strict=True)) == 1
    assert corrupt(d, 0.0, np.random.default_rng(seed)) == d
    assert drop(d, 1.0, np.random.default_rng(seed)) == b"" and drop(d, 0.0, np.random.default_rng(seed)) == d
