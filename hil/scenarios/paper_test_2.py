"""Scenario `paper-test-2`, the paper's test 2 (sec. 4.2, Figure 13): the robot drives the waypoints
(1, 1.5) -> (1, 4.5) -> (4, 4.5) -> (4, 1.5) twice round the lab's four cylinders on its own (the core's
[navigation] mode "waypoints": StarGazer localisation, VFH+ on the laser). The user holds the lead and
walks along without a command: the world's person follows the lead.
"""

from __future__ import annotations

from hil.rig import Scenario
from hil.rigfile import RigSpec
from hil.scenarios import evaluations
from pybullet_world.policy import ScriptedPolicy, UserPolicy

WAYPOINTS = ((1.0, 1.5), (1.0, 4.5), (4.0, 4.5), (4.0, 1.5))  # m, the lab's frame (the landmark map's)
LAPS = 2
DURATION = 400.0  # s of world time: both laps took 297 s on the rig (docs/navigation.md)


def policy(spec: RigSpec) -> UserPolicy:
    return ScriptedPolicy([])  # no command: the user walks where the lead pulls


def drive_command(t: float) -> tuple[float, float]:
    """Without the core (`--no-core`) the robot stands."""
    return 0.0, 0.0


SCENARIO = Scenario("paper-test-2", policy, drive_command, mode="waypoints", waypoints=WAYPOINTS, laps=LAPS,
                    duration=DURATION, evaluate=evaluations.paper_test_2)
