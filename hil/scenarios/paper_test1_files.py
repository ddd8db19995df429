"""Paper test 1's files: the CSV (one row per output tick, COLUMNS) and the figure (like Figures 11-12),
from rows however they were made: by the in-process script (hil.scenarios.paper_test1) or from the core's
telemetry in a rig run's recording (`rows_from_recording`)."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from core import description
from core.kinematics import Chain, fk_batch
from hil.scenarios.series import Series

TICK_HZ = 50.0
COLUMNS = (
    "t",
    "hand_x",
    "hand_y",
    "hand_z",
    "shoulder_l_x",
    "shoulder_l_y",
    "shoulder_l_z",
    "shoulder_r_x",
    "shoulder_r_y",
    "shoulder_r_z",
    "torso_x",
    "torso_y",
    "torso_z",
    "D_SH",
    "theta_E",
    "theta_H",
    "theta_V",
    "O_S",
    "O_T",
    "O_D",
    "reason",
)
Row = tuple[float | str, ...]
NAN3 = (math.nan,) * 3


def rows_from_recording(s: Series) -> list[Row]:
    """One row per /core/cycle: t from the first cycle, the hand (EKF), the skeleton the cycle used,
    eq. 13-17's geometry, the outputs and the gate's reason."""
    start = s.start or 0.0
    rows: list[Row] = []
    for c in s.cycles:
        hand, skel, g, out = c["hand"], c["skeleton"], c["geometry"], c["outputs"]
        used = skel is not None and skel["used"]
        rows.append((
            float(c["t"]) - start,
            *(hand["position"] if hand is not None else NAN3),
            *(skel["left_shoulder"] if used else NAN3),
            *(skel["right_shoulder"] if used else NAN3),
            *(skel["torso"] if used else NAN3),
            *((g["d_sh"], g["theta_e"], g["theta_h"], g["theta_v"]) if g is not None else (math.nan,) * 4),
            out["o_s"], out["o_t"], math.nan if out["o_d"] is None else out["o_d"],
            out["reason"],
        ))
    return rows


def true_hand_from_recording(s: Series) -> NDArray[np.float64] | None:
    """The handle's true position in the base frame at each cycle: forward kinematics of the linkage's
    true joint angles (/truth/state), the newest sample at the cycle's time."""
    if s.joints is None or not s.cycles:
        return None
    t, theta = s.joints
    chain = Chain.from_linkage(description.load().linkage)
    at = np.array([c["t"] for c in s.cycles], dtype=float)
    index = np.clip(np.searchsorted(t, at + 1e-9, "right") - 1, 0, None)
    return fk_batch(chain, theta[index])[0]


def write_csv(path: Path, rows: Sequence[Row]) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for row in rows:
            w.writerow([v if isinstance(v, str) else f"{v:.6g}" for v in row])


def plot(path: Path, rows: Sequence[Row], true_hand: NDArray[np.float64] | None, title: str) -> None:
    """Heights (hand above torso?), angles (Figure 11), distances and outputs (Figure 12), the ticks in
    which the outputs were gated shaded by reason."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    col = {c: i for i, c in enumerate(COLUMNS)}
    data = np.array([[math.nan if isinstance(v, str) else v for v in r] for r in rows], dtype=float)
    tick = np.arange(len(rows))
    reason = [r[-1] for r in rows]
    fig, axes = plt.subplots(4, 1, figsize=(13, 11), sharex=True, constrained_layout=True)
    fig.suptitle(title)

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
    if true_hand is not None:
        ax.plot(tick, true_hand[:, 2], "k:", lw=1, label="hand z (truth)")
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
