"""The core's upper-body tracker on rendered sequences (pybullet_world/person.py) through the emulated
Kinect's sensing model at 320x240: median joint errors (mm) at 0.6-1.5 m, the share of frames tracked,
and the time per frame (ms, median) on this machine."""

from __future__ import annotations

import statistics
import time

import numpy as np

from core import description
from core.upper_body import UpperBodyTracker
from firmware_emulators.kinect import HFOV, VFOV, sense
from pybullet_world import person
from pybullet_world.raycast import Intrinsics

NAMES = ("torso", "left_shoulder", "right_shoulder", "head")
HEADS = ("torso", "L sh", "R sh", "head")


def main() -> None:
    robot = description.load()
    r, t = robot.kinect.rotation, robot.kinect.translation
    floor = -float(robot.linkage.mount[2])
    k = Intrinsics.from_fov(320, 240, np.degrees(HFOV), np.degrees(VFOV))
    tracker = UpperBodyTracker(r, t, (HFOV, VFOV), floor)
    rng = np.random.default_rng(0)
    errors: dict[str, list[float]] = {name: [] for name in NAMES}
    times = []
    print(f"{'sequence':18s} {'tracked':>8s} " + " ".join(f"{h:>7s}" for h in HEADS) + "  (median mm)")
    for seq in person.sequences(floor):
        per: dict[str, list[float]] = {name: [] for name in errors}
        tracked = 0
        frames = list(person.render(seq, r, t, k))
        for i, frame in enumerate(frames):
            depth = sense(frame.depth, rng)
            t0 = time.perf_counter()
            body = tracker.track(depth, i * 33333)
            times.append(time.perf_counter() - t0)
            dist = float(np.hypot(*frame.truth.torso[:2]))
            if not body.tracked:
                continue
            tracked += 1
            if not 0.6 <= dist <= 1.5:
                continue
            for name in per:
                est = getattr(body, name)
                if est is not None:
                    per[name].append(float(np.linalg.norm(est - getattr(frame.truth, name))) * 1000)
        for name in errors:
            errors[name] += per[name]
        med = [f"{statistics.median(per[n]):7.1f}" if per[n] else "      -" for n in NAMES]
        print(f"{seq.name:18s} {tracked:4d}/{len(frames):<3d} {' '.join(med)}")
    med = [f"{statistics.median(errors[n]):7.1f}" for n in NAMES]
    print(f"{'all':18s} {'':8s} {' '.join(med)}")
    print(f"tracker: {statistics.median(times) * 1e3:.2f} ms per 320x240 frame (median of {len(times)}; "
          f"p90 {np.percentile(times, 90) * 1e3:.2f} ms)")


if __name__ == "__main__":
    main()
