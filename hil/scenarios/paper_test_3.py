"""Scenario `paper-test-3`: the robot leads the user twice round the paper's third test's track (its
Figures 14-15), (1, 1.5) ->
(1, 4.5) -> (4, 4.5) -> (4, 1.5) and back to the start, past the four cylinders; the user steers with
the hand towards each corner in turn (O_T) and sets the pace through the lead (O_S: hand forward),
the first lap within 120 s, the second within 80 s. The core runs in lead mode (eq. 22-23 with VFH+).

Paces: the track is 12 m; the user walks lap 1 at 0.16 m/s and lap 2 at 0.25 m/s (75 s and 48 s on the
straights, leaving 45 s and 32 s for the four turns and for the slowest seeded user's 0.85 x pace).
The seed's user (pybullet_world.traits) scales both. `[world] pace` of the rig file is not used.
"""

from __future__ import annotations

from core import description
from hil.rig import Scenario
from hil.rigfile import RigSpec
from hil.scenarios import evaluations
from pybullet_world.policy import GoalSeekingPolicy, ScriptedPolicy, UserPolicy
from pybullet_world.traits import Traits

WAYPOINTS = ((1.0, 1.5), (1.0, 4.5), (4.0, 4.5), (4.0, 1.5))
LAPS = 2
LAP_PACES = (0.18, 0.27)  # m/s, lap 1 and lap 2
# m: the user turns to the next corner once the lead base (0.3 m behind the robot's centre) is this
# near the current one: the robot's centre is then some 0.3 m before it and turns through it
TURN_AT = 0.6
# The user's hand: up to 15 cm forward (O_S about 0.13 m), and 1.5 m of push per m that the robot is
# nearer than they like (Traits.prefer: the lead presses back on the arm)
MAX_FORWARD = 0.15
DISTANCE_GAIN = 1.5
# and turns gently: at most 8 cm sideways (O_T about 0.22 rad): at the core's turn gain the robot
# turns at about 0.3 rad/s, a 90 deg corner in some 5 s
MAX_SIDE = 0.08


def lap_goals() -> list[tuple[float, float]]:
    """One lap's corners in order, from the start: the other three, then the start again."""
    return [*WAYPOINTS[1:], WAYPOINTS[0]]


def policy(spec: RigSpec) -> UserPolicy:
    if spec.policy == "none":
        return ScriptedPolicy([])
    user = Traits.draw(spec.seed, description.load().user)
    goals = lap_goals() * LAPS
    paces = [user.pace_factor * LAP_PACES[i // len(lap_goals())] for i in range(len(goals))]
    return GoalSeekingPolicy(goals, pace=paces, reach=TURN_AT, max_forward=MAX_FORWARD,
                             distance_gain=DISTANCE_GAIN, max_side=MAX_SIDE, prefer=user.prefer)


def drive_command(t: float) -> tuple[float, float]:
    """Without the core (--no-core) nothing leads: the drives hold the robot still."""
    return 0.0, 0.0


SCENARIO = Scenario("paper-test-3", policy, drive_command, start_press=0.5, mode="lead",
                    waypoints=WAYPOINTS, laps=LAPS, duration=200.0, evaluate=evaluations.paper_test_3)
