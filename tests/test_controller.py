"""The lead controller (eq. 22-23): limits always hold, zero outputs give zero commands, the sign of turns."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from core import description
from core.controller import Gains, LeadController
from core.outputs import OutputRules, Skeleton

DESC = description.load()
CONTROL = DESC.control
DT = 1.0 / CONTROL.rate_hz
GAINS = Gains(speed=1.0, turn=1.5)

finite = st.floats(-5.0, 5.0, allow_nan=False)
distance = st.one_of(st.floats(0.0, 5.0), st.just(math.nan))  # O_D is NaN without a skeleton
outputs = st.tuples(st.one_of(finite, st.just(math.nan)), finite, distance,
                    st.sampled_from(["", "", "", "grip_lost", "not_started", "stream_lost:imu"]))


@given(st.lists(outputs, min_size=1, max_size=200), st.floats(0.0, 20.0), st.floats(0.0, 20.0))
def test_limits_always_hold(steps: list[tuple[float, float, float, str]], k_v: float, k_h: float) -> None:
    c = LeadController(CONTROL, Gains(k_v, k_h))
    v, w = 0.0, 0.0
    eps = 1e-12
    for o_s, o_t, o_d, hold in steps:
        cmd = c.step(o_s, o_t, o_d, hold)
        assert 0.0 <= cmd.v <= CONTROL.max_speed
        assert abs(cmd.omega) <= CONTROL.max_turn_rate + eps
        assert abs(cmd.v - v) <= CONTROL.max_accel * DT + eps
        assert abs(cmd.omega - w) <= CONTROL.max_turn_accel * DT + eps
        if hold or not all(map(math.isfinite, (o_s, o_t, o_d))):
            assert cmd.hold and math.isnan(cmd.p_e)
            assert abs(cmd.v) <= abs(v) and abs(cmd.omega) <= abs(w)  # never speeds up while held
        v, w = cmd.v, cmd.omega


def test_zero_outputs_give_zero_commands() -> None:
    c = LeadController(CONTROL, GAINS)
    for _ in range(100):
        cmd = c.step(0.0, 0.0, CONTROL.desired_distance, "")  # user at p_d, hand at the trims
        assert (cmd.v, cmd.omega, cmd.p_e, cmd.h_e, cmd.hold) == (0.0, 0.0, 0.0, 0.0, "")


def test_a_hold_decelerates_to_rest_within_the_limits() -> None:
    c = LeadController(CONTROL, GAINS)
    for _ in range(200):
        c.step(2.0, -1.0, 0.0, "")  # push forward, turn: full speed and turn rate
    assert c.v == CONTROL.max_speed and c.omega == CONTROL.max_turn_rate
    cycles = 0
    while c.v or c.omega:
        cmd = c.step(2.0, -1.0, 0.0, "grip_lost")
        assert cmd.hold == "grip_lost"
        cycles += 1
    assert cycles == math.ceil(max(CONTROL.max_speed / CONTROL.max_accel,
                                   CONTROL.max_turn_rate / CONTROL.max_turn_accel) / DT - 1e-9)


def test_never_backwards_when_the_user_is_far() -> None:
    c = LeadController(CONTROL, GAINS)
    for _ in range(50):
        cmd = c.step(0.0, 0.0, 3.0, "")
        assert cmd.p_e < 0 and cmd.v == 0.0


def test_a_hand_to_the_users_right_turns_the_robot_right() -> None:
    """Through the real output rules: a right-handed user behind the robot (base frame x forward, y left),
    facing it; the hand held out to the user's right (the robot's -y) gives O_T > 0 (eq. 20) and must
    give a clockwise (negative) yaw rate; to the left, counter-clockwise."""
    rules = OutputRules(DESC.user, DESC.outputs)
    rules.press_start()
    skel = Skeleton(left_shoulder=(-1.0, 0.18, 0.35), right_shoulder=(-1.0, -0.18, 0.35),
                    torso=(-1.0, 0.0, 0.1))
    reach = 0.45  # within L_UA + L_LA, forward of the right shoulder, above the torso
    commands = {}
    for side, dy in (("right", -0.25), ("left", 0.25)):
        dx = math.sqrt(reach**2 - dy**2)
        out = rules.compute((-1.0 + dx, -0.18 + dy, 0.3), skel)
        assert out.reason.value == ""
        c = LeadController(CONTROL, GAINS)
        for _ in range(10):
            cmd = c.step(out.o_s, out.o_t, out.o_d, "")
        commands[side] = (out.o_t, cmd.omega)
    assert commands["right"][0] > 0 and commands["right"][1] < 0
    assert commands["left"][0] < 0 and commands["left"][1] > 0
