"""`lead-hil paper-test1 --out DIR`: section 4.2's first test replayed through the core (FK, EKF, outputs).

Writes DIR/paper_test1.csv (one row per output tick) and DIR/paper_test1.png (like Figures 11-12). The
same test on the rig is `lead-hil run paper-test-1` (hil.scenarios.paper_test_1): its verdict writes
these files, by the same writer (hil.scenarios.paper_test1_files), from the core's telemetry. This one
stays for what the rig cannot give: the exact hand known, the EKF's error against it, and both EKF modes.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from core import description
from hil import arguments
from hil.scenarios.paper_test1 import BEND, Replay, replay
from hil.scenarios.paper_test1_files import COLUMNS, TICK_HZ, plot, write_csv


def register(sub: Any) -> None:
    p = sub.add_parser("paper-test1", help="replay the paper's first test through the core; CSV + plot")
    p.add_argument("--out", required=True, type=arguments.out_dir, help="output directory")
    p.add_argument("--description", type=arguments.config_file, default=description.DEFAULT_PATH,
                   help="robot description")
    p.add_argument("--mode", choices=("discrete", "paper"), default="discrete", help="EKF procedure")
    p.add_argument("--seed", type=arguments.seed, default=1, help="sensor noise seed")
    p.set_defaults(func=run)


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
    write_csv(csv_path, rep.rows)
    plot(png_path, rep.rows, rep.true_hand,
         "Paper test 1 replayed: hand -> linkage encoders + IMU -> FK -> EKF -> outputs (50 Hz ticks)")
    for line in summary(rep):
        print(line)
    print(f"CSV: {csv_path}")
    print(f"PNG: {png_path}")
    return 0
