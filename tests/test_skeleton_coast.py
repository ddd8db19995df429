"""The skeleton carried on the hand while the Kinect has lost the user (core/skeleton_coast.py)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from core.outputs import Skeleton, user_distance
from core.skeleton_coast import SkeletonCoast

coord = st.floats(-2.0, 2.0, allow_nan=False)
vec = st.tuples(coord, coord, coord)
SKELETON = Skeleton((-0.7, 0.2, 0.35), (-0.7, -0.2, 0.35), (-0.75, 0.0, 0.1))


@given(vec, vec, st.floats(0.0, 2.0))
def test_the_body_keeps_its_place_relative_to_the_hand(hand0: tuple, hand1: tuple, dt: float) -> None:
    coast = SkeletonCoast(2.0)
    coast.seen(10.0, SKELETON, hand0)
    s = coast.carried(10.0 + dt, hand1)
    assert s is not None
    for before, after in zip((SKELETON.left_shoulder, SKELETON.right_shoulder, SKELETON.torso),
                             (s.left_shoulder, s.right_shoulder, s.torso), strict=True):
        assert after[0] - hand1[0] == pytest.approx(before[0] - hand0[0], abs=1e-9)
        assert after[1] - hand1[1] == pytest.approx(before[1] - hand0[1], abs=1e-9)
        assert after[2] == before[2]  # heights as seen


def test_a_user_who_walks_back_with_the_hand_reads_farther() -> None:
    coast = SkeletonCoast(2.0)
    coast.seen(0.0, SKELETON, (-0.3, -0.2, 0.3))
    s = coast.carried(0.5, (-0.4, -0.2, 0.3))  # the hand 10 cm further behind the robot
    assert s is not None and user_distance(s) == pytest.approx(user_distance(SKELETON) + 0.1, abs=0.01)


def test_nothing_is_carried_past_the_coast_without_a_hand_or_before_a_skeleton() -> None:
    coast = SkeletonCoast(1.5)
    assert coast.carried(0.0, (0.0, 0.0, 0.0)) is None
    coast.seen(0.0, SKELETON, (-0.3, 0.0, 0.3))
    assert coast.carried(1.5, (-0.3, 0.0, 0.3)) is not None
    assert coast.carried(1.51, (-0.3, 0.0, 0.3)) is None
    assert coast.carried(0.5, None) is None
    assert coast.carried(0.5, (math.nan, 0.0, 0.0)) is None
    coast.seen(2.0, SKELETON, None)  # a skeleton without a hand estimate: nothing to carry it on
    assert coast.carried(2.1, (-0.3, 0.0, 0.3)) is None
    with pytest.raises(ValueError):
        SkeletonCoast(-1.0)
