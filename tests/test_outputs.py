"""Output rules (eq. 13-21): golden values, invariances, gates with reasons, trim, start, handedness."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from core import description
from core.outputs import OutputRules, Reason, Skeleton, body_normal, geometry, user_distance

DESC = description.load()
USER = DESC.user
LEFTY = dataclasses.replace(USER, handedness="left")
# an upright user 0.9 m behind the base origin, facing the robot (+x), z up
SKEL = Skeleton((-0.9, 0.2, 0.35), (-0.9, -0.2, 0.35), (-0.9, 0.0, 0.05))
TRIM = math.hypot(USER.upper_arm, USER.lower_arm)


def hand_at(d: float, azimuth_deg: float, elevation_deg: float, skel: Skeleton = SKEL) -> tuple[float, ...]:
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    s = skel.right_shoulder
    return (
        s[0] + d * math.cos(el) * math.cos(az),
        s[1] + d * math.cos(el) * math.sin(az),
        s[2] + d * math.sin(el),
    )


def started(user: description.User = USER) -> OutputRules:
    rules = OutputRules(user, DESC.outputs)
    rules.press_start()
    return rules


def test_body_normal_points_from_the_user_to_the_robot() -> None:
    n = np.array(body_normal(SKEL))
    towards_robot = -np.array(SKEL.torso) / np.linalg.norm(SKEL.torso)
    assert n @ towards_robot > 0.99 * np.linalg.norm(n)


def test_golden_values() -> None:
    # hand straight ahead at the default trim distance: eq. 18 makes both outputs zero, elbow at 90 deg
    out = started().compute(hand_at(TRIM, 0, 0), SKEL)
    assert out.reason is Reason.LIVE
    g = out.geometry
    assert g is not None
    assert (g.d_sh, g.theta_e, g.theta_h, g.theta_v) == pytest.approx((TRIM, math.pi / 2, math.pi / 2, 0.0))
    assert (out.o_s, out.o_t) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert out.o_d == pytest.approx(math.hypot(0.9, 0.25))  # centroid (-0.9, 0, 0.25)
    # 30 deg to the user's left, 10 cm further, 20 deg down: theta_H = acos(cos 20 sin 30), theta_V = the
    # angle off the forward normal, acos(cos 20 cos 30); the arm straight at D_SH = L_UA + L_LA
    out = started().compute(hand_at(TRIM + 0.1, 30, -20), SKEL)
    assert out.o_s == pytest.approx(0.1)
    assert out.o_t == pytest.approx(math.acos(math.cos(math.radians(20)) * 0.5) - math.pi / 2)
    assert out.geometry is not None
    assert out.geometry.theta_v == pytest.approx(
        math.acos(math.cos(math.radians(20)) * math.cos(math.radians(30)))
    )
    straight = geometry(hand_at(USER.upper_arm + USER.lower_arm, 0, 0), SKEL, USER)
    assert straight is not None and straight.theta_e == pytest.approx(0.0, abs=1e-6)


points = arrays(np.float64, (4, 3), elements=st.floats(-1.5, 1.5))


def well_formed(p: np.ndarray) -> bool:
    sl, sr, t, h = p
    n = np.cross(sr - sl, t - sl)
    return bool(np.linalg.norm(sr - sl) > 0.05 and np.linalg.norm(n) > 1e-3 and np.linalg.norm(h - sr) > 0.05)


@given(
    points,
    arrays(np.float64, 3, elements=st.floats(-np.pi, np.pi)),
    arrays(np.float64, 3, elements=st.floats(-3, 3)),
)
def test_angles_and_distance_are_invariant_under_rigid_motion(
    p: np.ndarray, rv: np.ndarray, shift: np.ndarray
) -> None:
    assume(well_formed(p))
    R = Rotation.from_rotvec(rv).as_matrix()
    moved = p @ R.T + shift
    a = geometry(tuple(p[3]), Skeleton(*map(tuple, p[:3])), USER)  # type: ignore[arg-type]
    b = geometry(tuple(moved[3]), Skeleton(*map(tuple, moved[:3])), USER)  # type: ignore[arg-type]
    assert a is not None and b is not None
    assert (b.d_sh, b.theta_h, b.theta_v, b.theta_e) == pytest.approx(
        (a.d_sh, a.theta_h, a.theta_v, a.theta_e), abs=1e-7
    )
    o_d = user_distance(Skeleton(*map(tuple, p[:3] @ R.T)))  # type: ignore[arg-type]
    assert o_d == pytest.approx(user_distance(Skeleton(*map(tuple, p[:3]))), abs=1e-12)  # type: ignore[arg-type]


@given(st.floats(0.05, 0.8), st.floats(-80, 80), st.floats(-80, 80), st.floats(0.0, 60.0))
@settings(max_examples=300)
def test_outputs_are_exactly_zero_with_the_right_reason_when_a_gate_fails(
    d: float, az: float, el: float, bend: float
) -> None:
    b = math.radians(bend)
    hip = np.array([-0.9, 0.0, -0.15])
    rot = Rotation.from_rotvec([0, b, 0])  # bending forward about the hip
    skel = Skeleton(
        *(
            tuple(hip + rot.apply(np.array(j) - hip))
            for j in (SKEL.left_shoulder, SKEL.right_shoulder, SKEL.torso)
        )
    )  # type: ignore[arg-type]
    hand = hand_at(d, az, el, skel)
    out = started().compute(hand, skel)
    g = geometry(hand, skel, USER)
    assert g is not None
    if g.d_sh > USER.upper_arm + USER.lower_arm:
        expected = Reason.GRIP_LOST
    elif hand[2] <= skel.torso[2]:
        expected = Reason.HAND_BELOW_TORSO
    elif g.theta_v >= math.pi / 4:
        expected = Reason.BENT_WAIST
    else:
        expected = Reason.LIVE
    assert out.reason is expected
    if expected is Reason.LIVE:
        assert (out.o_s, out.o_t) == (g.d_sh - TRIM, g.theta_h - math.pi / 2)
    else:
        assert (out.o_s, out.o_t) == (0.0, 0.0)
    assert out.o_d == user_distance(skel)  # always produced


@given(
    st.floats(0.2, 0.5),
    st.floats(-30, 30),
    st.floats(-25, 10),
    arrays(np.float64, 3, elements=st.floats(-1, 1)),
)
def test_outputs_are_continuous_inside_the_gates(
    d: float, az: float, el: float, direction: np.ndarray
) -> None:
    assume(np.linalg.norm(direction) > 0.1)
    rules = started()
    hand = np.array(hand_at(d, az, el))
    a = rules.compute(tuple(hand), SKEL)  # type: ignore[arg-type]
    b = rules.compute(tuple(hand + 1e-6 * direction / np.linalg.norm(direction)), SKEL)  # type: ignore[arg-type]
    assert a.reason is b.reason is Reason.LIVE
    assert abs(a.o_s - b.o_s) <= 1.01e-6 and abs(a.o_t - b.o_t) < 1e-5


@given(st.floats(0.2, 0.5), st.floats(-30, 30), st.floats(-25, 10))
def test_trim_zeroes_the_outputs_at_that_pose(d: float, az: float, el: float) -> None:
    rules = started()
    hand = hand_at(d, az, el)
    assert rules.press_trim(hand, SKEL)
    out = rules.compute(hand, SKEL)
    assert out.reason is Reason.LIVE and (out.o_s, out.o_t) == (0.0, 0.0)


def test_trim_is_refused_without_hand_skeleton_or_grip() -> None:
    rules = started()
    assert not rules.press_trim(None, SKEL)
    assert not rules.press_trim(hand_at(0.4, 0, 0), None)
    assert not rules.press_trim(hand_at(0.7, 0, 0), SKEL)
    assert (rules.trim_speed, rules.trim_turn) == (DESC.outputs.trim_speed, DESC.outputs.trim_turn)


def test_start_button_and_missing_inputs_give_reasons() -> None:
    rules = OutputRules(USER, DESC.outputs)
    hand = hand_at(0.5, 10, 0)
    assert rules.compute(hand, SKEL).reason is Reason.NOT_STARTED
    rules.press_start()
    assert rules.compute(hand, SKEL).reason is Reason.LIVE
    none = rules.compute(hand, None)
    assert none.reason is Reason.NO_SKELETON and math.isnan(none.o_d) and (none.o_s, none.o_t) == (0, 0)
    assert rules.compute(None, SKEL).reason is Reason.NO_HAND
    rules.press_start()  # toggles: stopped again
    assert rules.compute(hand, SKEL).reason is Reason.NOT_STARTED


@given(st.floats(0.2, 0.5), st.floats(-30, 30), st.floats(-25, 10))
def test_left_handed_is_the_mirror_image(d: float, az: float, el: float) -> None:
    """Mirror the scene through the x-z plane: a right-handed user becomes a left-handed one."""
    hand = hand_at(d, az, el)

    def mirror(p: tuple[float, ...]) -> tuple[float, float, float]:
        return (p[0], -p[1], p[2])

    mirrored = Skeleton(mirror(SKEL.right_shoulder), mirror(SKEL.left_shoulder), mirror(SKEL.torso))
    right = started(USER).compute(hand, SKEL)
    left = started(LEFTY).compute(mirror(hand), mirrored)
    assert right.reason is left.reason is Reason.LIVE
    assert left.o_s == pytest.approx(right.o_s, abs=1e-12)
    assert left.o_t == pytest.approx(-right.o_t, abs=1e-12)  # the hand went the other way
    assert left.o_d == pytest.approx(right.o_d, abs=1e-12)
    # moving the hand to the user's left lowers O_T for both hands
    assert started(USER).compute(hand_at(d, az + 5, el), SKEL).o_t < right.o_t
    lefty_more_left = mirror(hand_at(d, az - 5, el))
    assert started(LEFTY).compute(lefty_more_left, mirrored).o_t < left.o_t
