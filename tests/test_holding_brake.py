"""The drives' holding brakes (issue 15: a stopped robot holds still): engaged whenever a drive's power
stage is off, and in the world a braked wheel holds up to the brake's torque."""

from __future__ import annotations

import numpy as np
import pytest
from world_helpers import world

from firmware_emulators.cia402.drive import Cia402Drive
from firmware_emulators.cia402.power import State


def test_a_drive_s_brake_holds_whenever_its_power_stage_is_off() -> None:
    drive = Cia402Drive(1)
    for state in State:
        drive.power.state = state
        powered = state in (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE)
        assert drive.brake_engaged is not powered
        assert drive.truth().brake == (0.0 if powered else pytest.approx(13.0))  # 1.3 N m x 10:1


@pytest.mark.slow
def test_a_braked_robot_holds_still_where_one_with_its_drives_off_is_pushed_away() -> None:
    moved = {}
    for brake in (0.0, 13.0):
        w = world()  # the user holds the handle and stands behind it
        w.robot.set_wheel_torques(0.0, 0.0)
        w.robot.set_wheel_brakes(brake, brake)
        w.step(240)
        start = w.pose().position.copy()
        w.step(2400)  # 10 s
        moved[brake] = float(np.linalg.norm((w.pose().position - start)[:2]))
        w.close()
    assert moved[0.0] > 0.02 and moved[13.0] < 0.001  # measured: 0.047 m and 0.03 mm
