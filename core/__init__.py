"""The intelligent lead's production core: drivers, kinematics, EKF, output rules, navigation, control.

Runs unchanged on the robot and in the harness; imports nothing from hil, firmware_emulators or
pybullet_world (tests/test_layout.py enforces it).
"""
