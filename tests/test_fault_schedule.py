"""Faults as data (hil/faults): the command-line form, the rig file's table, the schedule's edges."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from core.config import ConfigError, Section
from hil.faults.fault import Fault, from_section, parse
from hil.faults.kind import FaultKind, Param, registry
from hil.faults.schedule import Schedule

KINDS = registry([
    FaultKind("grip.release", "the user lets go of the handle", ("user",), needs_duration=True),
    FaultKind("kinect.occlusion", "an object between the user and the Kinect", ("kinect",),
              (Param("coverage", 1.0, 0.0, 1.0), Param("side", "left", choices=("left", "right"))),
              needs_duration=True),
    FaultKind("drive.emcy", "a drive reports an error", ("left", "right"),
              (Param("code", 0x2310, 0, 0xFFFF),)),
])

times = st.floats(0.0, 1000.0, allow_nan=False).map(lambda x: round(x, 3))


@st.composite
def faults(draw: st.DrawFn) -> Fault:
    kind = KINDS[draw(st.sampled_from(sorted(KINDS)))]
    duration = draw(times.filter(lambda d: d > 0)) if kind.needs_duration else draw(times)
    params = {p.name: (draw(st.sampled_from(p.choices)) if p.choices else
                       float(draw(st.integers(int(p.min), int(p.max))))) for p in kind.params}
    return Fault(kind.name, draw(st.sampled_from(kind.targets)), draw(times), duration, params)


@given(faults())
def test_the_command_line_form_reads_back_as_the_same_fault(f: Fault) -> None:
    assert parse(f.text(), KINDS) == f


def test_a_short_form_takes_the_kind_s_defaults() -> None:
    f = parse("kinect.occlusion@12.5+3", KINDS)
    assert f == Fault("kinect.occlusion", "kinect", 12.5, 3.0, {"coverage": 1.0, "side": "left"})
    assert parse("drive.emcy@4:target=right,code=8977", KINDS).target == "right"


@pytest.mark.parametrize(("text", "key", "problem"), [
    ("grip.release", "--fault grip.release", "KIND@START"),
    ("grip.drop@3+1", "--fault grip.drop@3+1.kind", "unknown fault kind 'grip.drop'"),
    ("grip.release@3", "--fault grip.release@3.duration", "give it a duration"),
    ("grip.release@-1+2", "--fault grip.release@-1+2.start", "outside"),
    ("grip.release@soon+2", "--fault grip.release@soon+2.start", "expected a number"),
    ("kinect.occlusion@1+1:coverage=2", "--fault kinect.occlusion@1+1:coverage=2.params.coverage", "outside"),
    ("kinect.occlusion@1+1:colour=red", "--fault kinect.occlusion@1+1:colour=red.params.colour",
     "unknown key"),
    ("kinect.occlusion@1+1:side", "--fault kinect.occlusion@1+1:side", "not KEY=VALUE"),
    ("drive.emcy@1:target=middle", "--fault drive.emcy@1:target=middle.target", "not one of left, right"),
])
def test_a_bad_fault_is_one_error_naming_the_part(text: str, key: str, problem: str) -> None:
    with pytest.raises(ConfigError) as e:
        parse(text, KINDS)
    assert e.value.key == key and problem in str(e.value)


def test_a_rig_file_table_is_read_with_its_file_and_key() -> None:
    sec = Section({"kind": "kinect.occlusion", "start": 2, "duration": 1.5, "params": {"coverage": 0.5}},
                  "rig.toml", "faults[0]")
    assert from_section(sec, KINDS).params == {"coverage": 0.5, "side": "left"}
    bad = Section({"kind": "kinect.occlusion", "start": 2, "duration": 1, "when": 3}, "rig.toml", "faults[1]")
    with pytest.raises(ConfigError, match=r"rig.toml: faults\[1\].when: unknown key"):
        from_section(bad, KINDS)


def test_a_kind_declared_twice_is_refused() -> None:
    with pytest.raises(ValueError, match="declared twice"):
        registry(KINDS.values(), [KINDS["grip.release"]])


@given(st.lists(faults(), max_size=8), st.lists(st.floats(0.0, 2500.0, allow_nan=False), max_size=30))
def test_steps_of_any_length_hand_out_every_edge_once_in_time_order(fs: list[Fault], ts: list[float]) -> None:
    schedule = Schedule(fs)
    seen = []
    for t in [*sorted(ts), math.inf]:
        got = schedule.due(t)
        assert all(e.time <= t for e in got)
        seen += got
    assert [e.time for e in seen] == sorted(e.time for e in seen)
    assert sorted((e.fault.text(), e.starts) for e in seen) == sorted(
        [(f.text(), True) for f in fs] + [(f.text(), False) for f in fs if f.duration > 0])
    for e in seen:  # a fault's own start comes before its end
        if not e.starts:
            assert seen.index(next(s for s in seen if s.fault is e.fault and s.starts)) < seen.index(e)


@given(st.lists(faults(), max_size=8), times)
def test_the_recorded_schedule_reads_back_the_same(fs: list[Fault], t: float) -> None:
    schedule = Schedule(fs)
    back = Schedule.from_json(schedule.to_json(), KINDS)
    assert back.faults == schedule.faults
    assert back.active(t) == schedule.active(t)
    assert all(f.start <= t < f.end for f in schedule.active(t))
