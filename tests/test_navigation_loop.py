"""Test 2 in closed loop (tests/nav_sim.py): the waypoint follower and VFH+ drive the course twice
round the four cylinders on the localiser's estimate from drifting wheels, misaligned landmarks and
misread landmark ids."""

from __future__ import annotations

import statistics

import pytest
from nav_sim import COURSE, run_course


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_the_course_twice_without_collision(seed: int) -> None:
    run = run_course(seed)
    assert run.follower is not None and run.localiser is not None
    points = len(COURSE.points)
    reached = [(r.lap, r.index) for r in run.follower.reached]
    assert reached == [(lap, i) for lap in range(COURSE.laps) for i in range(points)]
    errors = run.errors()
    assert max(errors) < 0.1  # the localiser against the truth
    # reached on the estimate within the radius: the truth is within it plus the estimate's error
    assert all(d <= COURSE.reach_radius + max(errors) for d in run.reached_truth)
    assert min(run.clearance) > 0.0  # the robot's disc never touched a cylinder
    jumps, steps = run.fix_jumps(), run.estimate_steps()
    assert max(steps) < max(jumps) / 4  # the fixes' cuts blended in, not stepped
    assert run.misreads > 10 and run.localiser.rejected == run.misreads and run.localiser.relocated == 0
    print(f"\nseed {seed}: {len(run.commands) / 50:.1f} s, waypoints reached at truth distances "
          f"{', '.join(f'{d:.3f}' for d in run.reached_truth)} m; "
          f"minimum clearance {min(run.clearance):.3f} m; "
          f"pose error mean {statistics.fmean(errors):.3f} max {max(errors):.3f} m (fixes: mean "
          f"{statistics.fmean(abs(complex(dx, dy)) for _, dx, dy in run.fix_offsets):.3f}); "
          f"landmark-change jumps of the fixes max {max(jumps):.3f} m, of the estimate per cycle max "
          f"{max(steps):.4f} m; fixes accepted {run.localiser.accepted}, rejected {run.localiser.rejected} "
          f"of {run.misreads} misread")
