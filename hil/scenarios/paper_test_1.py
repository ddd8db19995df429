"""Scenario `paper-test-1`: section 4.2's first test on the rig. The robot stands (the core's mode
"stand": outputs computed, the robot held still); the simulated user makes Figure 5's motions with the
handle, every device on its wire and the core as its own process.

Ticks are the core's control cycles (50 Hz) from its first one; the user's script counts from its first
step, which is that cycle's (the world holds still during the core's start-up). Timeline, after the
in-process script (hil.scenarios.paper_test1), the shake of Figure 11 over all of it:
- 0-30 the hand below the torso (gated: hand_below_torso), the start pressed at tick 10; 30-50 it rises;
- 50-85 pushed forward (speed up), 85-115 pulled back (slow down), 115-145 moved left (turn left);
- from tick 150 the waist bends, the hand lifted with the handle (ticks 170-195), so that theta_V is past
  45 deg over ticks 200-250: the user's bend is rate-limited (1 rad/s), and the core's tracker, which
  keeps the torso joint below the shoulders, sees the shoulders drop below the hand only in a deep bend;
  the waist straightens from tick 247;
- 300-345 moved right (turn right); 350-380 the hand goes down below the torso again.
"""

from __future__ import annotations

import math
from pathlib import Path

from hil.rig import Scenario
from hil.rigfile import RigSpec
from hil.scenarios import evaluations
from hil.scenarios.paper_test1 import smooth
from hil.scenarios.paper_test1_files import TICK_HZ
from hil.verdict import Evaluation
from pybullet_world.policy import UserCommand, UserObservation, UserPolicy

TICKS = 400
START_TICK = 10
BEND = (200, 250)  # ticks in which theta_V is past its 45 deg limit (the verdict checks them)
BEND_RAD = 1.2  # rad: the waist's bend (its shoulders stay above the tracker's 1.2 m minimum)
RAISED = 0.08  # m above the neutral grip while steering: theta_V stays well under 45 deg in the turns
LIFTED = 0.30  # m above it while bent: the handle stays up as the shoulders come down over it

FORWARD = ((50, 0.0), (58, 0.10), (75, 0.10), (85, 0.0), (93, -0.10), (107, -0.10), (115, 0.0))
LEFT = ((115, 0.0), (123, 0.15), (137, 0.15), (145, 0.0), (300, 0.0), (310, -0.15), (335, -0.15),
        (345, 0.0))
UP = ((0, -0.15), (30, -0.15), (50, RAISED), (170, RAISED), (195, LIFTED), (245, LIFTED), (265, RAISED),
      (350, RAISED), (380, -0.15))
WAIST = ((150, 0.0), (151, BEND_RAD), (247, BEND_RAD), (248, 0.0))  # the rate limit makes the ramps


class PaperTest1Policy:
    """Figure 5's motions on the script's timeline, from the user's first step."""

    def __init__(self) -> None:
        self.t0: float | None = None

    def command(self, obs: UserObservation) -> UserCommand:
        if self.t0 is None:
            self.t0 = obs.t
        t = obs.t - self.t0
        k = t * TICK_HZ
        return UserCommand(hand_forward=smooth(k, FORWARD) + 0.008 * math.sin(2 * math.pi * 1.3 * t),
                           hand_left=smooth(k, LEFT),
                           hand_up=smooth(k, UP) + 0.006 * math.sin(2 * math.pi * 0.9 * t + 1.0),
                           waist_bend=smooth(k, WAIST))


def policy(spec: RigSpec) -> UserPolicy:
    return PaperTest1Policy()


def drive_command(t: float) -> tuple[float, float]:
    return 0.0, 0.0  # the robot stands


TIMELINE = evaluations.Test1Timeline(BEND, upright=(50, 150), motions=(
    ("push", 60, 75, "o_s", 1), ("pull", 95, 107, "o_s", -1),
    ("left", 125, 137, "o_t", -1), ("right", 312, 335, "o_t", 1)))  # O_T < 0 turns left (eq. 20)


def evaluate(mcap: Path) -> Evaluation:
    """The verdict (hil.scenarios.evaluations), and the CSV and figure beside the recording."""
    return evaluations.paper_test_1(mcap, TIMELINE)


SCENARIO = Scenario("paper-test-1", policy, drive_command, start_press=START_TICK / TICK_HZ, mode="stand",
                    duration=TICKS / TICK_HZ, evaluate=evaluate)
