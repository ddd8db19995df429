"""Real-time factor of the world alone and with its range sensors rendered through the ray caster.

A 10 s walk (the robot circling the four cylinders at 0.5 m/s on its speed loop, the user following
and steering) in four configurations: physics + user + truth; + laser at 40 Hz; + depth at 30 Hz at
320x240; + depth at 640x480. Prints, per configuration, the median over the runs of the real-time
factor and of each part's cost in ms per simulated second (wall clock, perf_counter: a benchmark),
and the real-time factor by this process's CPU time (what it would get with a core to itself).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections import defaultdict

from core import description
from pybullet_world.policy import ScriptedPolicy, Segment, UserCommand
from pybullet_world.robot import WheelSpeedServo
from pybullet_world.world import World

RATES = {"joints": 250.0, "imu": 100.0, "wheels": 250.0, "pose": 50.0, "skeleton": 30.0}
CONFIGS = {
    "world (physics + user + truth)": {},
    "+ laser 40 Hz": {"laser": 40.0},
    "+ laser + depth 320x240 30 Hz": {"laser": 40.0, "depth": (30.0, 320, 240)},
    "+ laser + depth 640x480 30 Hz": {"laser": 40.0, "depth": (30.0, 640, 480)},
}
RADIUS, SPEED = 1.7, 0.5  # m, m/s: around the cylinders' block, clear of the walls


def steering() -> ScriptedPolicy:
    motions = [UserCommand(), UserCommand(hand_forward=0.06), UserCommand(hand_left=0.1),
               UserCommand(hand_forward=-0.05), UserCommand(hand_left=-0.08)]
    return ScriptedPolicy([Segment(2.0 * i, m) for i, m in enumerate(motions)])


def run(desc: description.RobotDescription, config: dict[str, object], seconds: float) -> dict[str, float]:
    """Seconds of wall time per part, per simulated second; 'rtf' is the real-time factor."""
    cost: dict[str, float] = defaultdict(float)
    with World(desc, policy=steering(), start=(2.75, 3.0 - RADIUS, 0.0)) as w:
        servo = WheelSpeedServo(w.robot)
        w.laser(), w.depth(160, 120)  # compile the caster's kernels outside the timing
        rates = dict(RATES)
        if "laser" in config:
            rates["laser"] = float(config["laser"])  # type: ignore[arg-type]
        depth = config.get("depth")
        if depth is not None:
            rates["depth"] = depth[0]  # type: ignore[index]
        due = dict.fromkeys(rates, 0.0)
        steps = round(seconds / w.dt)
        start, cpu = time.perf_counter(), time.process_time()
        for _ in range(steps):
            t0 = time.perf_counter()
            servo.command(SPEED, SPEED / RADIUS, w.dt)
            w.step()
            t1 = time.perf_counter()
            cost["physics + user"] += t1 - t0
            for name, rate in rates.items():
                if w.t + 1e-9 < due[name]:
                    continue
                due[name] += 1.0 / rate
                t0 = time.perf_counter()
                if name == "depth":
                    w.depth(depth[1], depth[2])  # type: ignore[index]
                else:
                    getattr(w, name)()
                cost[name if name in ("laser", "depth") else "truth"] += time.perf_counter() - t0
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    out = {k: v / seconds for k, v in cost.items()}
    out["rtf"] = seconds / wall
    out["cpu rtf"] = seconds / cpu  # what a core of its own would give: the machine is shared
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    desc = description.load()
    baseline = math.nan
    for name, config in CONFIGS.items():
        runs = [run(desc, config, args.seconds) for _ in range(args.runs)]
        med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        parts = {k: v for k, v in med.items() if k not in ("rtf", "cpu rtf")}
        total = sum(parts.values())
        baseline = med["rtf"] if math.isnan(baseline) else baseline
        shares = ", ".join(f"{k} {v * 1e3:.1f} ms/s ({100 * v / total:.0f}%)" for k, v in parts.items())
        print(f"{name}: real-time factor {med['rtf']:.1f}x (x{med['rtf'] / baseline:.2f} of the world alone, "
              f"{med['cpu rtf']:.1f}x by CPU time); {shares}")


if __name__ == "__main__":
    main()
