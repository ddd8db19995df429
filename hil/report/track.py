"""The track, as the paper's Figures 13-14: the robot's true path, the core's estimate of it (its jumps
where the landmark changes show), the user's path, the room with its cylinders and ceiling landmarks,
the scenario's waypoints, the start and the end."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hil.report.run_data import RunData, number
from hil.report.style import END, ESTIMATE, START, TRUTH, USER, WAYPOINT, Figure, finish, pyplot

MIN_SPAN, MARGIN = 1.0, 0.2  # m: a short run's track is not stretched to fill the figure


def estimate(data: RunData) -> np.ndarray:
    """The core's world pose per cycle (x, y), NaN before its first fix or in a cycle without one."""
    rows = []
    for c in data.cycles:
        est = (c.get("navigation") or {}).get("estimate") or {}
        rows.append((number(est.get("x")), number(est.get("y"))))
    return np.array(rows, dtype=float).reshape(-1, 2)


def _scene(ax: Any, scene: dict[str, Any]) -> None:
    plt = pyplot()
    w, h = scene["room"]
    ax.add_patch(plt.Rectangle((0, 0), w, h, fill=False, lw=2, color="0.3"))
    for i, (x, y, r) in enumerate(scene.get("cylinders", [])):
        ax.add_patch(plt.Circle((x, y), r, color="0.55", label="cylinder" if i == 0 else None))
    marks = scene.get("landmarks", [])
    if marks:
        _, lx, ly = zip(*marks, strict=True)
        ax.scatter(lx, ly, marker="s", s=22, facecolor="none", edgecolor="tab:cyan", label="landmark")
        for ident, x, y in marks:
            ax.annotate(str(ident), (x, y), xytext=(3, 3), textcoords="offset points", fontsize=6,
                        color="tab:cyan")


def _path(ax: Any, xy: np.ndarray, colour: str, label: str, **style: Any) -> None:
    ax.plot(xy[:, 0], xy[:, 1], color=colour, label=label, **style)


def _limits(ax: Any, scene: dict[str, Any] | None, drawn: list[np.ndarray]) -> None:
    """The room, or without one what was drawn, at least MIN_SPAN m each way, to the same scale."""
    if scene is not None:
        lo, hi = np.zeros(2), np.asarray(scene["room"], dtype=float)
    else:
        xy = np.vstack([d[np.isfinite(d).all(axis=1)] for d in drawn])
        lo, hi = xy.min(axis=0), xy.max(axis=0)
    centre, half = (lo + hi) / 2, np.maximum((hi - lo) / 2, MIN_SPAN / 2) + MARGIN
    ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
    ax.set_ylim(centre[1] - half[1], centre[1] + half[1])
    ax.set_aspect("equal")


def draw(data: RunData, out: Path) -> Figure:
    fig_ = Figure("track", "The track (Figures 13-14): paths, obstacles, landmarks and waypoints, world m")
    truth = np.array([(x, y) for _, x, y in data.robot], dtype=float).reshape(-1, 2)
    est = estimate(data)
    user = np.array([(number(u.get("x")), number(u.get("y"))) for u in data.user], dtype=float).reshape(-1, 2)
    if not len(truth):
        fig_.notes.append("no robot truth (/truth/robot) in this recording")
    if not np.isfinite(est).any():
        fig_.notes.append("no position estimate from the core (/core/cycle navigation.estimate)")
    if not len(user):
        fig_.notes.append("no user truth (/truth/user): the user's path is not drawn")
    if data.scene is None:
        fig_.notes.append("no scene (/truth/scene): the room, cylinders and landmarks are not drawn")
    waypoints = data.waypoints
    if not waypoints:
        fig_.notes.append("no waypoints in the run's metadata")
    if not len(truth) and not np.isfinite(est).any() and not len(user):
        return fig_

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 7.5), constrained_layout=True)
    if data.scene is not None:
        _scene(ax, data.scene)
    if len(user):
        _path(ax, user, USER, "user (truth)", lw=1, alpha=0.8)
    if len(truth):
        _path(ax, truth, TRUTH, "robot (truth)", lw=1.6)
    if np.isfinite(est).any():
        _path(ax, est, ESTIMATE, "robot (core's estimate)", lw=1, ls="--")
    if waypoints:
        wx, wy = zip(*waypoints, strict=True)
        ax.scatter(wx, wy, s=60, color=WAYPOINT, zorder=5, label="waypoint")
        for i, (x, y) in enumerate(waypoints):
            ax.annotate(str(i + 1), (x, y), xytext=(5, -10), textcoords="offset points", color=WAYPOINT)
    track = truth if len(truth) else user if len(user) else est[np.isfinite(est[:, 0])]
    ax.scatter(*track[0], s=80, color=START, zorder=6, label="start")
    ax.scatter(*track[-1], s=80, marker="X", color=END, zorder=6, label="end")
    _limits(ax, data.scene, [truth, est, user, np.array(waypoints or [], dtype=float).reshape(-1, 2)])
    finish(fig, ax, fig_, out, f"{data.scenario or 'run'}: robot track", "x (m)", "y (m)")
    return fig_
