"""core.drivers.unwrap: wraps are followed, a lone bad value is refused, a restart keeps the count
monotonic."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from core.drivers.unwrap import Unwrap

BITS, BOUND = 16, 1000
steps = st.lists(st.integers(0, BOUND), min_size=1, max_size=200)


@given(st.integers(0, (1 << BITS) - 1), steps)
def test_steps_within_the_bound_are_counted_across_any_number_of_wraps(start: int, run: list[int]) -> None:
    u, raw, total = Unwrap(BITS, BOUND), start, start
    assert u(raw) == (start, 0)
    for s in run:
        raw, total = (raw + s) % (1 << BITS), total + s
        assert u(raw) == (total, s)


@given(st.integers(0, (1 << BITS) - 1), steps, st.integers(0, 199), st.integers(-BOUND, BOUND))
def test_one_bad_value_is_refused_and_changes_nothing_else(start: int, run: list[int], at: int,
                                                           off: int) -> None:
    u, raw, total = Unwrap(BITS, BOUND), start, start
    u(raw)
    for i, s in enumerate(run):
        if i == at % len(run):  # half a range away from the count, whatever comes next
            assert u((raw + (1 << (BITS - 1)) + off) % (1 << BITS)) is None
        raw, total = (raw + s) % (1 << BITS), total + s
        assert u(raw) == (total, s)


@given(st.integers(0, (1 << BITS) - 1), steps, steps, st.integers(1, 50))
def test_a_restart_is_one_refused_value_then_the_count_goes_on(start: int, before: list[int],
                                                              after: list[int], resume: int) -> None:
    u, raw = Unwrap(BITS, BOUND), start
    counts = [u(raw)]
    for s in before:
        raw = (raw + s) % (1 << BITS)
        counts.append(u(raw))
    last = counts[-1]
    assert last is not None
    restart = (raw + (1 << (BITS - 1))) % (1 << BITS)  # far from where the counter was
    assert u(restart, resume) is None
    raw, total = restart, last[0] + resume
    for s in after:
        raw, total = (raw + s) % (1 << BITS), total + s
        assert u(raw, resume) == (total, s)


def test_forget_starts_a_new_stream_keeping_the_count() -> None:
    u = Unwrap(24, 1000)
    assert u((1 << 24) - 10) == ((1 << 24) - 10, 0) and u(15) == ((1 << 24) + 15, 25)
    u.forget()
    assert u(40) == ((1 << 24) + 40, 0)  # a new stream: no gap to the last, the wrap kept


@given(st.integers(0, (1 << BITS) - 1), steps, st.integers(BOUND + 1, 20 * BOUND), steps)
def test_a_gap_in_the_stream_is_counted_as_the_time_that_passed(start: int, before: list[int], gap: int,
                                                                after: list[int]) -> None:
    """The laser's cable pulled for a second while its timer ran on: the stamps after it are the time
    that passed, not a restart (before: one period, and every later scan 1 s in the past)."""
    u, raw, total = Unwrap(BITS, BOUND, max_gap=20 * BOUND), start, start
    u(raw)
    for s in before:
        raw, total = (raw + s) % (1 << BITS), total + s
        u(raw)
    raw, total = (raw + gap) % (1 << BITS), total + gap
    assert u(raw) is None  # one value alone could be a bad one
    for s in after:
        raw, total = (raw + s) % (1 << BITS), total + s
        assert u(raw) == (total, s)
