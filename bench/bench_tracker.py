"""The core's upper-body tracker on rendered sequences (pybullet_world/person.py) through the emulated
Kinect's sensing model: at 320x240, median joint errors (mm) at 0.6-1.5 m and the share of frames
tracked; at 320x240 and 640x480, the time per frame (ms, median) on this machine."""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass, field

import numpy as np
from timing import no_options

from core import description
from core.upper_body import UpperBodyTracker, load_kernels
from firmware_emulators.kinect import HFOV, VFOV, sense
from pybullet_world import person
from pybullet_world.raycast import Intrinsics

NAMES = ("torso", "left_shoulder", "right_shoulder", "head")
HEADS = ("torso", "L sh", "R sh", "head")
SIZES = ((320, 240), (640, 480))  # the first one's errors are the table


@dataclass
class Run:
    """One sequence at one size: errors (mm) at 0.6-1.5 m per joint, frames tracked, seconds per frame."""

    frames: int = 0
    tracked: int = 0
    errors: dict[str, list[float]] = field(default_factory=lambda: {name: [] for name in NAMES})
    times: list[float] = field(default_factory=list)


def run(seq: person.Sequence, size: tuple[int, int], tracker: UpperBodyTracker,
        rng: np.random.Generator) -> Run:
    k = Intrinsics.from_fov(*size, np.degrees(HFOV), np.degrees(VFOV))
    out = Run()
    for i, frame in enumerate(person.render(seq, tracker.rotation, tracker.translation, k)):
        depth = sense(frame.depth, rng)
        t0 = time.perf_counter()
        body = tracker.track(depth, i * 33333)
        out.times.append(time.perf_counter() - t0)
        out.frames += 1
        if not body.tracked:
            continue
        out.tracked += 1
        if not 0.6 <= float(np.hypot(*frame.truth.torso[:2])) <= 1.5:
            continue
        for name in NAMES:
            est = getattr(body, name)
            if est is not None:
                out.errors[name].append(float(np.linalg.norm(est - getattr(frame.truth, name))) * 1000)
    return out


def medians(errors: dict[str, list[float]]) -> str:
    return " ".join(f"{statistics.median(errors[n]):7.1f}" if errors[n] else "      -" for n in NAMES)


def main() -> None:
    no_options(__doc__)
    robot = description.load()
    floor = -float(robot.linkage.mount[2])
    load_kernels()  # as the core does at start: numba's compilation (or its cache's load) is not timed
    print(f"{'sequence':18s} {'tracked':>8s} " + " ".join(f"{h:>7s}" for h in HEADS) + "  (median mm)")
    timing = []
    for size in SIZES:
        tracker = UpperBodyTracker(robot.kinect.rotation, robot.kinect.translation, (HFOV, VFOV), floor)
        rng = np.random.default_rng(0)
        runs = [(seq.name, run(seq, size, tracker, rng)) for seq in person.sequences(floor)]
        times = [dt for _, one in runs for dt in one.times]
        tracked = sum(one.tracked for _, one in runs)
        p90 = np.percentile(times, 90) * 1e3
        timing.append(f"tracker: {statistics.median(times) * 1e3:.2f} ms per {size[0]}x{size[1]} frame "
                      f"(median of {len(times)}; p90 {p90:.2f} ms; {tracked} tracked)")
        if size != SIZES[0]:
            continue
        for name, one in runs:
            print(f"{name:18s} {one.tracked:4d}/{one.frames:<3d} {medians(one.errors)}")
        every = {n: [e for _, one in runs for e in one.errors[n]] for n in NAMES}
        print(f"{'all':18s} {'':8s} {medians(every)}")
    print("\n".join(timing))


if __name__ == "__main__":
    main()
