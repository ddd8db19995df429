"""The report's figures' common look: matplotlib without a display (Agg), the paper's colours for start
and waypoints (Figure 14: a red start, green en-route points), and the gates shaded by reason as
`lead-hil paper-test1` shades them."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from core.outputs import Reason

START, WAYPOINT, END = "tab:red", "tab:green", "black"
TRUTH, ESTIMATE, USER = "tab:blue", "tab:orange", "tab:purple"
OUT_OF_VIEW = "tab:red"  # the user outside the Kinect's field of view (the paper's lost skeleton at turns)
# none blue, the colour of the lines they shade
PALETTE = ("tab:purple", "tab:red", "tab:brown", "tab:pink", "tab:gray", "tab:orange", "tab:olive",
           "tab:cyan")
GATES = dict(zip((r.value for r in Reason if r is not Reason.LIVE), itertools.cycle(PALETTE)))
DPI = 100


@dataclass
class Figure:
    """One figure of the page: its PNG (None when there was nothing to draw) and what it lacks."""

    name: str  # the PNG's stem
    caption: str
    png: Path | None = None
    notes: list[str] = field(default_factory=list)  # what is not in it, and why


def pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig: Any, figure: Figure, out: Path) -> None:
    figure.png = out / f"{figure.name}.png"
    fig.savefig(figure.png, dpi=DPI)
    pyplot().close(fig)


def legend(ax: Any) -> None:
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)


def finish(fig: Any, ax: Any, figure: Figure, out: Path, title: str, xlabel: str, ylabel: str) -> None:
    """A one-axes figure labelled, its legend beside it, and saved."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    legend(ax)
    ax.set_title(title, fontsize=10)
    save(fig, figure, out)


def shade(ax: Any, t: np.ndarray, on: np.ndarray, colour: str, label: str | None) -> None:
    """The samples where `on` holds, shaded the axes' full height (each until the next sample)."""
    if on.any():
        ax.fill_between(t, 0, 1, where=on, step="post", transform=ax.get_xaxis_transform(), color=colour,
                        alpha=0.18, lw=0, label=label)


def shade_gates(ax: Any, t: np.ndarray, reasons: list[str], label: bool = False) -> None:
    """Each cycle whose outputs a gate forced to zero, shaded by the gate's reason."""
    for reason, colour in GATES.items():
        shade(ax, t, np.array([r == reason for r in reasons]), colour, f"gated: {reason}" if label else None)
    ax.grid(alpha=0.3)
