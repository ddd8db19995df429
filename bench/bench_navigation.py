"""Navigation at the control rate (50 Hz: 20 ms a cycle): microseconds per VFH+ step at the paper's sizes
(3 x 3 m window of 0.1 m cells: 31 x 31; 72 sectors of 5 deg; the laser's -90..90 deg at 0.25 deg, 721
beams), with and without a new scan, and per localiser prediction and fix. Scans are cast against the
lab's four cylinders from the course of test 2 (tests/nav_sim.py)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

import numpy as np  # noqa: E402
from nav_sim import LASER_ANGLES, NAV, _scan, lab_scene  # noqa: E402

from bench.timing import median_ms, no_options  # noqa: E402
from core.localisation import Fix, Localiser  # noqa: E402
from core.odometry import Pose2  # noqa: E402
from core.vfh import VfhPlus  # noqa: E402


def main() -> None:
    no_options(__doc__)
    rng = np.random.default_rng(0)
    scene = lab_scene()
    poses = [Pose2(1.0, 1.5 + 0.01 * k, math.pi / 2) for k in range(300)]  # up the first leg
    scans = [_scan(scene, p, rng) for p in poses]
    vfh = VfhPlus(NAV.vfh)
    for p, s in zip(poses[:50], scans[:50], strict=True):  # fill the grid
        vfh.step(p, s, LASER_ANGLES, math.pi / 2, 0.3)
    it = iter(range(50, 300))

    def with_scan() -> None:
        k = next(it)
        vfh.step(poses[k], scans[k], LASER_ANGLES, math.pi / 2, 0.3)

    def without_scan() -> None:
        vfh.step(poses[-1], None, None, math.pi / 2, 0.3)

    print(f"grid {NAV.vfh.cells}x{NAV.vfh.cells} cells of {NAV.vfh.cell} m, {NAV.vfh.n_sectors} sectors, "
          f"{LASER_ANGLES.size} beams; {int((vfh.grid.c > 0).sum())} cells occupied")
    print(f"VFH+ step with a new scan:  {median_ms(with_scan, n=200, warmup=5) * 1e3:7.0f} us")
    print(f"VFH+ step without a scan:   {median_ms(without_scan, n=200, warmup=5) * 1e3:7.0f} us")
    vfh.grid.c[:] = np.random.default_rng(1).integers(1, NAV.vfh.c_max + 1, vfh.grid.c.shape)
    held = median_ms(without_scan, n=200, warmup=5) * 1e3
    print(f"VFH+ step, every cell held: {held:7.0f} us (the worst case)")
    loc = Localiser(NAV.localisation)
    state = {"t": 0.0}
    loc.predict(0.0, Pose2(0.0, 0.0, 0.0), 0.0)
    loc.fix(Fix(0.0, 1.0, 1.5, math.pi / 2))

    def predict() -> None:
        state["t"] += 0.02
        loc.predict(state["t"], Pose2(0.006 * state["t"] / 0.02, 0.0, 0.0), 0.3 * state["t"])

    def fix() -> None:
        loc.fix(Fix(state["t"] - 0.03, 1.0, 1.5 + 0.3 * state["t"], math.pi / 2))

    print(f"localiser prediction:       {median_ms(predict, n=200, warmup=60) * 1e3:7.0f} us")
    print(f"localiser fix:              {median_ms(fix, n=200, warmup=5) * 1e3:7.0f} us")


if __name__ == "__main__":
    main()
