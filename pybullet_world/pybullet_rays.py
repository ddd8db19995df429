"""Range sensing through pybullet's own ray test: the slow reference the analytic caster is checked
against (1.8-6 ms per 1081-ray scan, see docs/world.md)."""

from __future__ import annotations

import numpy as np
import pybullet as p
from numpy.typing import NDArray

BATCH = 16383  # rayTestBatch's limit; one more silently returns nothing


def cast(client: int, origins: NDArray[np.float64], directions: NDArray[np.float64], max_range: float
         ) -> NDArray[np.float64]:
    """Distance along each (unit or not) direction to the first hit, in units of the direction's length;
    inf where nothing is hit within max_range (in the same units)."""
    n = len(directions)
    out = np.full(n, np.inf)
    origins = np.broadcast_to(origins, directions.shape)
    ends = origins + directions * max_range
    for lo in range(0, n, BATCH):
        hi = min(n, lo + BATCH)
        hits = p.rayTestBatch(origins[lo:hi].tolist(), ends[lo:hi].tolist(), physicsClientId=client)
        for i, h in enumerate(hits):
            if h[0] >= 0:
                out[lo + i] = h[2] * max_range
    return out
