"""The physical world of the paper's lab in pybullet: robot, lead linkage, user, obstacles, landmarks."""
