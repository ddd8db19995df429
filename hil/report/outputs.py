"""The lead's outputs over time, as the paper's Figures 11-12 and 15: O_S, O_T, O_D and θ_V (with its 45°
limit) per control cycle, the cycles a gate forced to zero shaded by the gate's reason."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hil.report.run_data import RunData, number
from hil.report.style import Figure, legend, pyplot, save, shade_gates

THETA_V_LIMIT = 45.0  # deg: the paper's gate on θ_V (sec. 3; Figure 11)


def cycle_times(data: RunData) -> np.ndarray:
    """Each cycle's time (s, the run's clock)."""
    return np.array([number(c.get("t")) for c in data.cycles], dtype=float)


def series(data: RunData, part: str, key: str) -> np.ndarray:
    """One number of each cycle's `part` (e.g. outputs.o_d), NaN where a cycle has none."""
    return np.array([number((c.get(part) or {}).get(key)) for c in data.cycles], dtype=float)


def reasons(data: RunData) -> list[str]:
    return [str((c.get("outputs") or {}).get("reason", "")) for c in data.cycles]


def draw(data: RunData, out: Path) -> Figure:
    fig_ = Figure("outputs", "The lead's outputs over time (Figures 11-12, 15); shaded: outputs forced to "
                             "zero, by the gate's reason")
    if not data.cycles:
        fig_.notes.append("no cycles of the core (/core/cycle) in this recording: was the core attached?")
        return fig_
    t, why = cycle_times(data), reasons(data)
    panels = [("O_S (m)", series(data, "outputs", "o_s")), ("O_T (rad)", series(data, "outputs", "o_t")),
              ("O_D (m)", series(data, "outputs", "o_d")),
              ("θ_V (deg)", np.degrees(series(data, "geometry", "theta_v")))]
    plt = pyplot()
    fig, axes = plt.subplots(len(panels), 1, figsize=(11, 9), sharex=True, constrained_layout=True)
    for i, (ax, (label, values)) in enumerate(zip(axes, panels, strict=True)):
        shade_gates(ax, t, why, label=i == 0)
        ax.plot(t, values, lw=1, label=label.split()[0])
        ax.set_ylabel(label)
        legend(ax)
    axes[-1].axhline(THETA_V_LIMIT, color="tab:red", ls="--", lw=1, label=f"θ_V limit {THETA_V_LIMIT:g}°")
    legend(axes[-1])
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(f"{data.scenario or 'run'}: sensor output per control cycle", fontsize=10)
    save(fig, fig_, out)
    return fig_
