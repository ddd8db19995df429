"""The user-robot distance over time with its mean (test 3, Figure 15; the paper measured 0.8101 m): the
truth (eq. 21 on the true shoulders and torso, /truth/user) beside the core's O_D, and p_d, the distance
the lead controller keeps (eq. 23); shaded, where the user is out of the Kinect's view (the paper's
skeleton lost at turns)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from core import description
from hil.report.outputs import cycle_times, series
from hil.report.run_data import RunData, number
from hil.report.style import ESTIMATE, OUT_OF_VIEW, TRUTH, Figure, finish, pyplot, shade


def truth(data: RunData) -> tuple[np.ndarray, np.ndarray]:
    """/truth/user's times and distances (m)."""
    return (np.array([u["t"] for u in data.user], dtype=float),
            np.array([number(u.get("distance")) for u in data.user], dtype=float))


def mean(values: np.ndarray) -> float | None:
    """The mean of the finite values, None if there are none."""
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else None


def draw(data: RunData, out: Path) -> Figure:
    fig_ = Figure("distance", "The user-robot distance over time and its mean: truth and O_D")
    t_true, d_true = truth(data)
    t_core, o_d = cycle_times(data), series(data, "outputs", "o_d")
    lines = [(t_true, d_true, "truth (/truth/user)", TRUTH), (t_core, o_d, "O_D (the core)", ESTIMATE)]
    if not len(d_true):
        fig_.notes.append("no user truth (/truth/user): the true distance is not drawn")
    if mean(o_d) is None:
        fig_.notes.append("no O_D in the core's cycles (no skeleton tracked, or no core)")
    drawn = [(t, d, label, colour) for t, d, label, colour in lines if mean(d) is not None]
    if not drawn:
        return fig_
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(11, 4), constrained_layout=True)
    for t, d, label, colour in drawn:
        m = mean(d)
        ax.plot(t, d, lw=1, color=colour, label=label)
        ax.axhline(m, color=colour, ls="--", lw=1, label=f"mean {m:.4f} m")
    out_of_view = np.array([u.get("in_view") is False for u in data.user])
    shade(ax, t_true, out_of_view, OUT_OF_VIEW, "user out of the Kinect's view")
    p_d = description.load().control.desired_distance
    ax.axhline(p_d, color="0.3", ls=":", lw=1, label=f"p_d {p_d:g} m")
    finish(fig, ax, fig_, out, f"{data.scenario or 'run'}: user-robot distance", "time (s)", "distance (m)")
    return fig_
