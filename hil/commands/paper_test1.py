"""`lead-hil paper-test1 --out DIR`: section 4.2's first test replayed through the core (FK, EKF, outputs).

Writes DIR/paper_test1.csv (one row per output tick) and DIR/paper_test1.png (like Figures 11-12).
"""

from __future__ import annotations

import csv
import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from core import description
from hil import arguments
from hil.scenarios.paper_test1 import BEND, COLUMNS, TICK_HZ, Replay, replay


def register(sub: Any) -> None:
    p = sub.add_parser("paper-test1", help="replay the paper's first test through the core; CSV + plot")
    p.add_argument("--out", required=True, type=arguments.out_dir, help="output directory")
    p.add_argument("--description", type=arguments.config_file, default=description.DEFAULT_PATH,
                   help="robot description")
    p.add_argument("--mode", choices=("discrete", "paper"), default="discrete", help="EKF procedure")
    p.add_argument("--seed", type=arguments.seed, default=1, help="sensor noise seed")
    p.set_defaults(func=run)


def write_csv(path: Path, rep: Replay) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for row in rep.rows:
            w.writerow([v if isinstance(v, str) else f"{v:.6g}" for v in row])


def plot(path: Path, rep: Replay) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    col = {c: i for i, c in enumerate(COLUMNS)}
    data = np.array([[math.nan if isinstance(v, str) else v for v in r] for r in rep.rows], dtype=float)
    tick = np.arange(len(rep.rows))
    reason = [r[-1] for r in rep.rows]
    fig, axes = plt.subplots(4, 1, figsize=(13, 11), sharex=True, constrained_layout=True)
    fig.suptitle(
        "Paper test 1 replayed: hand -> linkage encoders + IMU -> FK -> EKF -> outputs (50 Hz ticks)"
    )

    def shade(ax: Any, label: bool = False) -> None:
        for name, colour in (
            ("bent_waist", "tab:orange"),
            ("hand_below_torso", "tab:gray"),
            ("not_started", "tab:purple"),
        ):
            on = np.array([r == name for r in reason])
            ax.fill_between(
                tick,
                0,
                1,
                where=on,
                transform=ax.get_xaxis_transform(),
                color=colour,
                alpha=0.15,
                lw=0,
                label=f"gated: {name}" if label else None,
            )
        ax.grid(alpha=0.3)

    ax = axes[0]
    shade(ax, label=True)
    ax.plot(tick, data[:, col["hand_z"]], label="hand z (EKF)")
    ax.plot(tick, rep.true_hand[:, 2], "k:", lw=1, label="hand z (truth)")
    ax.plot(tick, data[:, col["torso_z"]], label="torso z (Kinect)")
    ax.set_ylabel("height in base frame (m)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.set_title("Hand above torso?", fontsize=10)

    ax = axes[1]
    shade(ax)
    for name in ("theta_H", "theta_V", "theta_E"):
        ax.plot(tick, np.degrees(data[:, col[name]]), label=name)
    ax.axhline(45, color="tab:red", ls="--", lw=1, label="theta_V limit 45 deg")
    ax.axhline(90, color="k", ls=":", lw=1)
    ax.set_ylabel("angle (deg)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.set_title("Calculated values (Figure 11)", fontsize=10)

    ax = axes[2]
    shade(ax)
    ax.plot(tick, data[:, col["D_SH"]], label="D_SH")
    ax.plot(tick, data[:, col["O_D"]], label="O_D")
    ax.set_ylabel("distance (m)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)

    ax = axes[3]
    shade(ax)
    ax.plot(tick, data[:, col["O_S"]], label="O_S (m)")
    ax.plot(tick, data[:, col["O_T"]], label="O_T (rad)")
    ax.set_ylabel("output")
    ax.set_xlabel(f"time tick (1/{TICK_HZ:g} s)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.set_title("Sensor output (Figure 12); shaded: outputs forced to zero, by reason", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def summary(rep: Replay) -> list[str]:
    est = np.array([r[1:4] for r in rep.rows], dtype=float)
    ok = ~np.isnan(est[:, 0])
    rms = 1000 * float(np.sqrt(np.mean(np.sum((est[ok] - rep.true_hand[ok]) ** 2, axis=1))))
    rms_fk = 1000 * float(np.sqrt(np.mean(np.sum((rep.linkage_hand[ok] - rep.true_hand[ok]) ** 2, axis=1))))
    reasons = Counter(str(r[-1]) or "live" for r in rep.rows)
    bend = [str(r[-1]) for r in rep.rows[BEND[0] + 10 : BEND[1] - 10]]
    o_d = np.array([r[COLUMNS.index("O_D")] for r in rep.rows], dtype=float)
    h = rep.health
    return [
        f"ticks: {len(rep.rows)} at {TICK_HZ:g} Hz; "
        + ", ".join(f"{k} {v}" for k, v in sorted(reasons.items())),
        f"bent-waist window (ticks {BEND[0]}-{BEND[1]}): outputs gated in {bend.count('bent_waist')}"
        f" of {len(bend)} inner ticks",
        f"hand position RMS error vs truth: EKF {rms:.1f} mm, linkage FK alone {rms_fk:.1f} mm",
        f"O_D mean {np.nanmean(o_d):.3f} m (always produced with a skeleton)",
        f"fusion: {h.mode}, {h.imu_samples} IMU + {h.encoder_samples} encoder samples, {h.late} late, "
        f"{h.duplicates} duplicates",
    ]


def run(args: Any) -> int:
    desc = description.load(args.description)
    rep = replay(desc, args.mode, args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    csv_path, png_path = args.out / "paper_test1.csv", args.out / "paper_test1.png"
    write_csv(csv_path, rep)
    plot(png_path, rep)
    for line in summary(rep):
        print(line)
    print(f"CSV: {csv_path}")
    print(f"PNG: {png_path}")
    return 0
