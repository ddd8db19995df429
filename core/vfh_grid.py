"""VFH+'s certainty grid: the active window of square cells around the robot, in its odometric frame,
updated from each laser scan and moved with the robot.

Update (HIMM, Borenstein & Koren 1991, the grid of VFH and VFH+): per scan, each cell a beam crosses
before its echo loses `miss`, each cell holding an echo gains `hit`, clipped to 0..`c_max`; per scan,
not per beam, so that the ~20 beams of a 0.25 deg laser through one near cell count once.
The window moves in whole cells: cells leaving it are forgotten, cells entering it start at 0.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray


class CertaintyGrid:
    def __init__(self, cells: int, cell: float, c_max: int, hit: int, miss: int) -> None:
        if cells % 2 != 1:
            raise ValueError("the active window needs an odd number of cells: the robot's cell is its centre")
        self.n = cells
        self.cell = cell
        self.c_max, self.hit, self.miss = c_max, hit, miss
        self.c = np.zeros((cells, cells), np.int16)  # [ix, iy]: x then y, the odometric frame's axes
        self.origin = (0, 0)  # the odometric cell index of c[0, 0]
        self._placed = False
        self._steps = np.arange(0.0, math.sqrt(2.0) * cells * cell / 2.0 + cell, cell / 2.0)

    def recentre(self, x: float, y: float) -> None:
        """Put the robot's cell (the one holding odometric point x, y) at the window's centre."""
        half = self.n // 2
        origin = (math.floor(x / self.cell) - half, math.floor(y / self.cell) - half)
        if self._placed and origin != self.origin:
            self.c = _shifted(self.c, origin[0] - self.origin[0], origin[1] - self.origin[1])
        self.origin, self._placed = origin, True

    def centres(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The odometric x and y (m) of every cell's centre, shaped like `c`."""
        i = (np.arange(self.n) + self.origin[0] + 0.5) * self.cell
        j = (np.arange(self.n) + self.origin[1] + 0.5) * self.cell
        return np.broadcast_to(i[:, None], (self.n, self.n)), np.broadcast_to(j[None, :], (self.n, self.n))

    def _mark(self, px: NDArray[np.float64], py: NDArray[np.float64]) -> NDArray[np.bool_]:
        """A flat mask of the cells holding any of the points (those outside the window dropped)."""
        ix = np.floor(px / self.cell).astype(np.intp) - self.origin[0]
        iy = np.floor(py / self.cell).astype(np.intp) - self.origin[1]
        inside = (ix >= 0) & (ix < self.n) & (iy >= 0) & (iy < self.n)
        mask = np.zeros(self.n * self.n, bool)
        mask[ix[inside] * self.n + iy[inside]] = True
        return mask

    def update(self, x: float, y: float, heading: float, ranges: NDArray[np.float64],
               angles: NDArray[np.float64]) -> None:
        """One scan from a sensor at odometric (x, y, heading): ranges (m; inf = no echo, nan = error)
        at angles (rad, in the sensor's frame, evenly spaced)."""
        use = ~np.isnan(ranges)
        r, a = ranges[use], angles[use] + heading
        echo = np.isfinite(r)
        hits = self._mark(x + r[echo] * np.cos(a[echo]), y + r[echo] * np.sin(a[echo]))
        # clearing: beams thinned to about half a cell apart at the window's corner (a 0.25 deg laser
        # has ~5 beams per half cell there: each would mark the same cells), sampled every half cell up
        # to half a cell short of the echo
        reach = self._steps[-1]
        spacing = abs(float(angles[1] - angles[0])) if angles.size > 1 else 1.0
        stride = max(1, int(self.cell / 2.0 / (reach * max(spacing, 1e-6))))
        r, a = r[::stride], a[::stride]
        length = np.minimum(r, reach)
        s = self._steps[None, :]
        along = s < (length - self.cell / 2.0)[:, None]
        crossed = self._mark((x + s * np.cos(a)[:, None])[along], (y + s * np.sin(a)[:, None])[along])
        flat = self.c.reshape(-1)
        flat[crossed] -= self.miss
        flat[hits] += self.hit
        np.clip(self.c, 0, self.c_max, out=self.c)


def _shifted(c: NDArray[np.int16], di: int, dj: int) -> NDArray[np.int16]:
    """The grid seen from a window `di`, `dj` cells further along x, y: new[i, j] = old[i + di, j + dj]."""
    n = c.shape[0]
    out = np.zeros_like(c)
    if abs(di) < n and abs(dj) < n:
        src_i, dst_i = slice(max(di, 0), n + min(di, 0)), slice(max(-di, 0), n + min(-di, 0))
        src_j, dst_j = slice(max(dj, 0), n + min(dj, 0)), slice(max(-dj, 0), n + min(-dj, 0))
        out[dst_i, dst_j] = c[src_i, src_j]
    return out
