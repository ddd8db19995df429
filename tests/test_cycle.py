"""The cycle gate: cycle k sees exactly the samples stamped before T_k, whatever the arrival order."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from core.cycle import CycleGate, Stream


def gated(first: float, **periods: float) -> tuple[CycleGate, dict[str, Stream]]:
    gate, streams = CycleGate(0.02, first=first), {n: Stream(p) for n, p in periods.items()}
    for name, s in streams.items():
        gate.add_stream(name, s)
    return gate, streams


def test_waits_for_the_sample_that_completes_a_stream() -> None:
    gate, s = gated(0.02, imu=0.01, encoders=0.004)
    s["imu"].newest, s["encoders"].newest = 0.010, 0.016
    assert gate.waiting_on() == ["imu", "encoders"]  # imu at 0.020 and encoders at 0.020 may follow
    s["encoders"].newest = 0.020
    assert gate.waiting_on() == ["imu"]
    s["imu"].newest = 0.020
    assert gate.ready()
    assert gate.advance() == pytest.approx(0.02)
    assert gate.due == pytest.approx(0.04)


def test_a_lost_stream_no_longer_holds_cycles_and_revives() -> None:
    gate, s = gated(0.02, imu=0.01, kinect=1 / 30)
    s["imu"].newest = 0.02
    assert gate.waiting_on() == ["kinect"]
    s["kinect"].lost = True
    assert gate.ready()
    s["kinect"].lost, s["kinect"].newest = False, -0.02  # a sample again: complete only up to 0.005
    assert gate.waiting_on() == ["kinect"]


def test_a_silent_stream_is_late_once_the_master_is_its_wait_past_the_cycle() -> None:
    gate, s = CycleGate(0.02, first=0.02, master="encoders", wait=0.06), {}
    for name, period in (("encoders", 0.004), ("kinect", 1 / 30)):
        s[name] = Stream(period)
        gate.add_stream(name, s[name])
    s["kinect"].newest = -0.01  # then nothing: unplugged
    s["encoders"].newest = 0.079  # not yet T_1 + 0.06
    assert gate.waiting_on() == ["kinect"] and gate.late() == ["kinect"]
    s["encoders"].newest = 0.080
    assert gate.ready()  # the cycle goes on without it
    s["encoders"].newest = 0.010  # the master itself is never late: it is the time base
    s["kinect"].newest = 0.020
    assert gate.waiting_on() == ["encoders"] and gate.late() == []
    with pytest.raises(ValueError, match="wait"):
        CycleGate(0.02, first=0.0, wait=0.0)


@given(st.floats(0.005, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 2.0))
def test_a_stream_holds_a_cycle_back_only_until_the_master_is_past_it_by_the_wait(
        wait: float, kinect: float, master: float) -> None:
    gate = CycleGate(0.02, first=0.0, master="encoders", wait=wait)
    streams = {"encoders": Stream(0.004, newest=master), "kinect": Stream(1 / 30, newest=kinect)}
    for name, st_ in streams.items():
        gate.add_stream(name, st_)
    held = "kinect" in gate.waiting_on()
    assert held == (gate.complete_until("kinect") < gate.due and master < gate.due + wait)


def test_skip_keeps_the_grid() -> None:
    gate = CycleGate(0.02, first=0.0)
    gate.skip_to(0.105)
    assert gate.due == pytest.approx(0.10)
    gate.skip_to(0.01)  # never goes back
    assert gate.due == pytest.approx(0.10)


def test_bad_periods_are_refused() -> None:
    with pytest.raises(ValueError):
        CycleGate(0.0, first=0.0)
    gate = CycleGate(0.02, first=0.0)
    with pytest.raises(ValueError, match="imu"):
        gate.add_stream("imu", Stream(-1.0))


periods = {"imu": 0.01, "encoders": 0.004, "kinect": 1 / 30, "laser": 0.025}


@st.composite
def schedules(draw):
    """Each stream's samples on its own clock (phase, +-10 % jitter), interleaved in a random order that
    keeps each stream's own order — as ports deliver them."""
    per_stream = {}
    for name, p in periods.items():
        t = draw(st.floats(0, p))
        ts = []
        while t < 0.5:
            ts.append(t)
            t += p * draw(st.floats(0.9, 1.1))
        per_stream[name] = ts
    order = draw(st.permutations([n for n, ts in per_stream.items() for _ in ts]))
    cursors = dict.fromkeys(per_stream, 0)
    arrivals = []
    for name in order:
        arrivals.append((name, per_stream[name][cursors[name]]))
        cursors[name] += 1
    return arrivals


def run(arrivals):
    """Feed samples in arrival order; at each cycle record which samples the cycle saw."""
    gate, streams = gated(0.02, **periods)
    seen: list[tuple[str, float]] = []
    cycles = []
    for name, t in arrivals:
        seen.append((name, t))
        streams[name].newest = max(streams[name].newest, t)
        while gate.ready() and gate.due < 0.45:
            tk = gate.advance()
            cycles.append((tk, sorted(s for s in seen if s[1] < tk)))
    return cycles


@settings(max_examples=60, deadline=None)
@given(schedules(), st.randoms())
def test_cycles_see_the_same_samples_whatever_the_interleaving(arrivals, rnd) -> None:
    # another interleaving of the same per-stream sequences: a stable shuffle by stream
    streams = {n: [a for a in arrivals if a[0] == n] for n in periods}
    other = []
    while any(streams.values()):
        name = rnd.choice([n for n, v in streams.items() if v])
        other.append(streams[name].pop(0))
    a, b = run(arrivals), run(other)
    assert a == b
    for tk, samples in a:  # and each cycle saw every sample stamped before it
        assert samples == sorted(s for s in arrivals if s[1] < tk)
