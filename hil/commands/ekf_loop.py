"""`lead-hil ekf-loop --out DIR`: the hand EKF in the real loop (pybullet walk on the rough floor, MAE2 and
MTi models, the core's fusion in four variants) against the world's truth; prints the table, writes
DIR/ekf_loop.png."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from core import description
from hil import arguments
from hil.scenarios.ekf_loop import (
    DURATION,
    ODOMETRY,
    STRAIGHT,
    TURN,
    VARIANTS,
    Figures,
    Recording,
    Trace,
    figures,
    odometry_error,
    record,
    replay,
)


def register(sub: Any) -> None:
    p = sub.add_parser("ekf-loop", help="hand EKF variants in the pybullet loop vs truth; table + plot")
    p.add_argument("--out", required=True, type=arguments.out_dir, help="output directory")
    p.add_argument("--description", type=arguments.config_file, default=description.DEFAULT_PATH,
                   help="robot description")
    p.add_argument("--seed", type=arguments.seed, default=1, help="world (rough floor) and sensor noise seed")
    p.add_argument("--floor", choices=("rough", "flat"), default="rough", help="the lab's floor")
    p.set_defaults(func=run)


HEADER = ("variant", "jitter mm", "RMS mm", "att. deg", "turn RMS mm", "turn max mm", "att. RMS deg",
          "att. max deg")


def table(figs: dict[str, Figures]) -> list[str]:
    def row(cells: tuple[str, ...]) -> str:
        return f"{cells[0]:<28}" + "".join(f"{c:>13}" for c in cells[1:])

    spans = ", ".join(f"{a:g}-{b:g} s" for a, b in STRAIGHT)
    lines = [f"straight ({spans}): jitter = RMS of the high-passed error; turn ({TURN[0]:g}-{TURN[1]:g} s)",
             row(HEADER)]
    for name, f in figs.items():
        lines.append(row((name, *(f"{v:.2f}" for v in (
            f.jitter_mm, f.straight_rms_mm, f.straight_attitude_deg, f.turn_rms_mm, f.turn_max_mm,
            f.turn_attitude_rms_deg, f.turn_attitude_max_deg)))))
    return lines


def plot(path: Path, rec: Recording, traces: dict[str, Trace]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(12, 10), sharex=True, constrained_layout=True)
    fig.suptitle("Hand estimate vs the world's truth (base frame): walk on the rough floor, 90 deg arc")
    for ax in axes:
        ax.axvspan(*TURN, color="tab:orange", alpha=0.12, lw=0)
        for a, b in STRAIGHT:
            ax.axvspan(a, b, color="tab:green", alpha=0.08, lw=0)
        ax.grid(alpha=0.3)
    for name, tr in traces.items():
        axes[0].semilogy(tr.t, 1000 * np.linalg.norm(tr.position_error, axis=1), lw=1, label=name)
        axes[1].semilogy(tr.t, np.degrees(tr.attitude_error), lw=1, label=name)
    axes[0].set_ylabel("position error (mm)")
    axes[0].legend(loc="upper left", fontsize=8)
    axes[1].set_ylabel("attitude error (deg)")
    axes[1].set_title("shaded: turn (orange), straight at speed (green)", fontsize=9)
    odo = np.array([(t, d[0]) for t, k, d in rec.samples if k == ODOMETRY])
    axes[2].plot(rec.t, np.degrees(rec.yaw_rate), "k", lw=1, label="base yaw rate (truth)")
    axes[2].plot(odo[:, 0], np.degrees(odo[:, 1]), lw=1, label="wheel odometry (drives' feedback)")
    axes[2].set_ylabel("yaw rate (deg/s)")
    axes[2].set_xlabel("time (s)")
    axes[2].legend(loc="upper left", fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args: Any) -> int:
    desc = description.load(args.description)
    rec = record(desc, args.seed, DURATION, args.floor)
    traces = replay(desc, rec)
    args.out.mkdir(parents=True, exist_ok=True)
    png = args.out / "ekf_loop.png"
    plot(png, rec, traces)
    rms, turn = odometry_error(rec)
    print(f"{args.floor} floor, seed {args.seed}, {DURATION:g} s; the base turned {turn:.1f} deg over the "
          f"arc; odometry's yaw rate vs the base's: RMS {rms:.1f} deg/s")
    for line in table({name: figures(traces[name]) for name in VARIANTS}):
        print(line)
    print(f"PNG: {png}")
    return 0 if all(math.isfinite(figures(t).turn_rms_mm) for t in traces.values()) else 1
