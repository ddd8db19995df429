"""The scenarios' track geometry (hil.scenarios.track_geometry) on generated tracks: clearance, waypoints
reached in order, lap splitting, episodes and the turns inside them."""

from __future__ import annotations

import itertools
import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from track_helpers import drive

from hil.scenarios.track_geometry import (
    Episode,
    cylinder_clearance,
    episodes,
    lap_times,
    mark_turning,
    reached_in_order,
    wall_clearance,
    yaw_rate,
)

ROOM = (5.0, 6.0)
coord = st.floats(0.0, 5.0, allow_nan=False)
cylinder = st.tuples(st.floats(0.5, 4.5), st.floats(0.5, 5.5), st.floats(0.05, 0.4))


@given(cylinder, st.floats(0.0, 2 * math.pi), st.floats(-0.3, 2.0), st.floats(0.1, 0.5))
def test_the_gap_to_one_cylinder_is_the_distance_between_the_surfaces(
        cyl: tuple[float, float, float], bearing: float, gap: float, radius: float) -> None:
    cx, cy, r = cyl
    d = r + radius + gap  # centre to centre
    x, y = np.array([cx + d * math.cos(bearing)]), np.array([cy + d * math.sin(bearing)])
    got = cylinder_clearance(x, y, radius, [cyl])
    assert abs(float(got[0]) - gap) < 1e-9


@given(st.lists(cylinder, min_size=1, max_size=6), st.lists(st.tuples(coord, coord), min_size=1, max_size=20),
       st.floats(0.1, 0.5))
def test_the_clearance_is_the_nearest_cylinders_and_overlap_is_negative(
        cyls: list[tuple[float, float, float]], points: list[tuple[float, float]], radius: float) -> None:
    x, y = np.array([p[0] for p in points]), np.array([p[1] for p in points])
    gap = cylinder_clearance(x, y, radius, cyls)
    each = np.array([cylinder_clearance(x, y, radius, [c]) for c in cyls])
    assert np.allclose(gap, each.min(axis=0))
    centre_inside = np.array([[math.hypot(px - cx, py - cy) < r for cx, cy, r in cyls] for px, py in points])
    assert np.all(gap[centre_inside.any(axis=1)] < 0)  # a footprint centred inside a cylinder overlaps it
    assert np.all(np.isinf(cylinder_clearance(x, y, radius, [])))


@given(st.floats(0.0, 5.0), st.floats(0.0, 6.0), st.floats(0.1, 0.5))
def test_the_wall_clearance_is_the_nearest_wall_less_the_radius(x: float, y: float, radius: float) -> None:
    got = float(wall_clearance(np.array([x]), np.array([y]), radius, ROOM)[0])
    assert math.isclose(got, min(x, 5.0 - x, y, 6.0 - y) - radius, abs_tol=1e-12)


TRACK = [(1.0, 1.5), (1.0, 4.5), (4.0, 4.5), (4.0, 1.5)]


@given(st.integers(1, 3), st.lists(st.floats(0.2, 1.5), min_size=12, max_size=12), st.floats(0.0, 5.0))
def test_laps_of_a_driven_track_are_split_at_each_laps_last_waypoint(
        laps: int, speeds: list[float], start: float) -> None:
    route = TRACK * laps
    t, x, y, at = drive(route, speeds)
    t = t + start
    reached = reached_in_order(t, x, y, route, 0.3)
    assert all(r is not None for r in reached)
    done = [float(r) for r in reached if r is not None]
    assert done == sorted(done)
    for r, exact in zip(done, at, strict=True):  # reached on the way in, no earlier than 0.3 m before
        assert r <= exact + start + 1e-9
    split = lap_times(reached, len(TRACK), start)
    assert len(split) == laps and all(s is not None and s > 0 for s in split)
    assert math.isclose(sum(s for s in split if s is not None), done[-1] - start, abs_tol=1e-9)


@given(st.lists(st.floats(0.2, 1.5), min_size=3, max_size=3))
def test_waypoints_are_looked_for_in_order(speeds: list[float]) -> None:
    # passing the third point before the second counts for nothing: it is reached only when revisited
    route = [(1.0, 1.0), (3.0, 1.0), (2.0, 1.0), (4.0, 1.0)]
    t, x, y, _ = drive([(1.0, 1.0), (3.0, 1.0), (4.0, 1.0)], speeds)
    reached = reached_in_order(t, x, y, route, 0.3)
    assert reached[0] is not None and reached[1] is not None
    assert reached[2] is None and reached[3] is None  # never back at (2, 1) after (3, 1)
    assert lap_times(reached, 4, 0.0) == [None]


@given(st.lists(st.booleans(), max_size=60), st.floats(0.01, 0.1))
def test_episodes_are_the_runs_of_the_condition(flags: list[bool], dt: float) -> None:
    t = np.arange(len(flags)) * dt
    on = np.array(flags, dtype=bool)
    found = episodes(t, on)
    rises = sum(1 for i, f in enumerate(flags) if f and (i == 0 or not flags[i - 1]))
    assert len(found) == rises
    for e in found:
        inside = (t >= e.start - 1e-12) & (t < e.end - 1e-12)
        assert on[inside].all()  # the condition holds from its start up to (not at) its end
        last = round(e.end / dt)
        assert last == len(flags) - 1 or not on[last]  # it ends where it stops holding (or at the end)
    assert all(a.end <= b.start for a, b in itertools.pairwise(found))


@given(st.lists(st.booleans(), min_size=1, max_size=60), st.floats(0.05, 1.0), st.floats(0.1, 0.5))
def test_an_episode_is_turning_when_the_robot_turns_inside_it(flags: list[bool], rate: float,
                                                              threshold: float) -> None:
    t = np.arange(len(flags)) * 0.02
    on = np.array(flags)
    turning_inside = mark_turning(episodes(t, on), t, np.where(on, rate, 0.0), threshold)
    assert all(e.turning == (rate > threshold) for e in turning_inside)
    turning_outside = mark_turning(episodes(t, on), t, np.where(on, 0.0, rate), threshold)
    assert not any(e.turning for e in turning_outside)  # a turn just before or after is not inside


def test_a_constant_turn_has_its_rate() -> None:
    t = np.linspace(0.0, 2.0, 101)
    assert np.allclose(yaw_rate(t, 0.35 * t), 0.35)
    assert Episode(1.0, 2.5).duration == 1.5
