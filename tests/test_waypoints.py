"""The waypoint follower (core/waypoints.py): points in order, laps, the reach radius, the bearing."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from core import description
from core.navigation_config import NavigationConfig
from core.odometry import Pose2
from core.waypoints import WaypointFollower, WaypointParams
from hil.scenarios import paper_test_2

FOLLOWING = NavigationConfig.from_description(description.load()).following
COURSE = WaypointParams.course(paper_test_2.WAYPOINTS, paper_test_2.LAPS, FOLLOWING)


def test_the_paper_course() -> None:
    assert paper_test_2.SCENARIO.waypoints == ((1.0, 1.5), (1.0, 4.5), (4.0, 4.5), (4.0, 1.5))  # sec. 4.2
    assert paper_test_2.SCENARIO.laps == 2
    assert (COURSE.reach_radius, COURSE.speed) == (0.3, 0.3)


@given(st.lists(st.tuples(st.floats(-10, 10), st.floats(-10, 10)), min_size=1, max_size=6),
       st.integers(1, 3), st.floats(0.05, 1.0), st.floats(0.0, 0.99))
def test_driving_at_each_bearing_visits_every_point_in_order(points: list[tuple[float, float]], laps: int,
                                                              radius: float, approach: float) -> None:
    """A robot that steps along the bearing it is given reaches every point of every lap, in order,
    each within the radius, and is told to stop (None) after the last."""
    f = WaypointFollower(WaypointParams(tuple(points), radius, laps, 0.3))
    pose = Pose2(20.0, 20.0, 0.0)
    step = radius * (1.0 - approach) + 1e-3  # never jumps over the reach disc
    legs = [(20.0, 20.0), *points * laps]
    length = sum(math.dist(a, b) for a, b in itertools.pairwise(legs))
    for _ in range(int(length / step) + 10):  # straight at each point: never more steps than the path
        bearing = f.update(pose)
        if bearing is None:
            break
        pose = Pose2(pose.x + step * math.cos(bearing), pose.y + step * math.sin(bearing), bearing)
    assert f.done and f.goal is None and f.update(pose) is None
    order = [(lap, i) for lap in range(laps) for i in range(len(points))]
    assert [(r.lap, r.index) for r in f.reached] == order
    assert all(r.distance <= radius for r in f.reached)


def test_the_bearing_points_at_the_goal() -> None:
    f = WaypointFollower(COURSE)
    assert f.update(Pose2(0.0, 0.0, 2.0)) == pytest.approx(math.atan2(1.5, 1.0))
    assert f.update(Pose2(1.1, 1.4, 0.0)) == pytest.approx(math.atan2(3.1, -0.1))  # reached: on to the next
    assert [(r.lap, r.index) for r in f.reached] == [(0, 0)]
