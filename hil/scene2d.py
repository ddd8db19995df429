"""A small analytic 2D scene (walls as segments, cylinders as circles) with exact, vectorised ray
intersection: truth for the laser's bench runner and tests until the world's ray caster is used."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Scene2D:
    walls: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 4)))  # x0 y0 x1 y1 (m)
    cylinders: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))  # cx cy r (m)

    def ranges(self, x: float, y: float, heading: float, angles: NDArray[np.float64]) -> NDArray[np.float64]:
        """Distance along each ray from (x, y) at heading + angle to the first surface, inf if none."""
        a = heading + np.asarray(angles, dtype=np.float64)
        d = np.stack([np.cos(a), np.sin(a)], axis=1)  # (N, 2)
        best = np.full(len(a), np.inf)
        if len(self.walls):
            p0 = self.walls[:, :2] - (x, y)  # (M, 2)
            e = self.walls[:, 2:] - self.walls[:, :2]
            # ray t*d = p0 + s*e  ->  t = cross(p0, e) / cross(d, e), s = cross(p0, d) / cross(d, e)
            den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                t = (p0[None, :, 0] * e[None, :, 1] - p0[None, :, 1] * e[None, :, 0]) / den
                s = (p0[None, :, 0] * d[:, None, 1] - p0[None, :, 1] * d[:, None, 0]) / den
            # a ray through a wall's end (a room's corner) rounds to just outside both walls: the ends
            # count with a tolerance (hypothesis found (0.609375, 0.609375) at 225 deg)
            hit = (np.abs(den) > 1e-12) & (t > 0) & (s >= -1e-9) & (s <= 1 + 1e-9)
            best = np.minimum(best, np.where(hit, t, np.inf).min(axis=1))
        if len(self.cylinders):
            c = self.cylinders[:, :2] - (x, y)
            r = self.cylinders[:, 2]
            b = d @ c.T  # (N, M): projection of each centre on each ray
            disc = b**2 - (c**2).sum(axis=1)[None, :] + r[None, :] ** 2
            with np.errstate(invalid="ignore"):
                root = np.sqrt(disc)
            near = b - root
            t = np.where(near > 0, near, b + root)  # from inside a cylinder, its far wall
            best = np.minimum(best, np.where((disc >= 0) & (t > 0), t, np.inf).min(axis=1))
        return best


def paper_arena() -> Scene2D:
    """The room of the paper's sec. 4.2 test: four 0.5 m cylinders, in a 5 m x 6 m room."""
    w, h = 5.0, 6.0
    walls = np.array([[0, 0, w, 0], [w, 0, w, h], [w, h, 0, h], [0, h, 0, 0]], dtype=np.float64)
    cyl = np.array([[2.0, 2.5, 0.25], [2.0, 3.5, 0.25], [3.5, 2.5, 0.25], [3.5, 3.5, 0.25]])
    return Scene2D(walls, cyl)
