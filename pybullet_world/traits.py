"""Who the user is: height, arm lengths, pace and comfortable distance, drawn from a seed.

A rig's seed gives one reproducible user (its own random stream, so the other seeded parts of the
world are unchanged). Right-handed always, as the paper assumes and as the core is configured: the
core reads the user's handedness and arm lengths from its robot description, which the rig does not
change per run (docs/world.md, "User").
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from pybullet_world.spec import User as UserSpec
from pybullet_world.walking import Walk

STANDARD_HEIGHT = 1.75  # m: the body model's proportions (user.Dimensions) are a 1.75 m adult's
PREFER_INSIDE = 0.05  # m
USER_STREAM = 14  # the user's random stream: numpy's SeedSequence((seed, USER_STREAM))


@dataclass(frozen=True)
class Traits:
    height: float  # m
    upper_arm: float  # m, L_UA
    lower_arm: float  # m, L_LA
    pace_factor: float  # the user's pace / the scenario's nominal pace
    near: float  # m, the comfortable band (walking.Walk)
    far: float
    stop: float  # m, where they stand behind a standing robot
    handedness: str = "right"

    @classmethod
    def standard(cls, spec: UserSpec) -> Traits:
        """The description's user: 1.75 m, its L_UA and L_LA, the nominal pace."""
        walk = Walk()
        return cls(STANDARD_HEIGHT, spec.upper_arm, spec.lower_arm, 1.0, walk.near, walk.far, walk.stop,
                   spec.handedness)

    @classmethod
    def draw(cls, seed: int, spec: UserSpec) -> Traits:
        """One adult: height N(1.72, 0.07) m in [1.58, 1.88]; arms the description's scaled with the
        height, each +-3% (1 sigma) more; pace x N(1, 0.05) in [0.9, 1.1]; the band's near edge
        U(0.66, 0.74) m, its width U(0.1, 0.15) m (beyond it the linkage is stretched: the pull is felt)
        and the stop U(0.04, 0.08) m inside it, all three
        in proportion to the height (a longer stride keeps more room)."""
        rng = np.random.default_rng((seed, USER_STREAM))
        height = float(np.clip(rng.normal(1.72, 0.06), 1.6, 1.84))
        scale = height / STANDARD_HEIGHT
        upper, lower = (float(a * scale * np.clip(rng.normal(1.0, 0.03), 0.91, 1.09))
                        for a in (spec.upper_arm, spec.lower_arm))
        pace = float(np.clip(rng.normal(1.0, 0.05), 0.9, 1.1))
        near = float(rng.uniform(0.66, 0.74))
        far, stop = near + float(rng.uniform(0.1, 0.15)), near - float(rng.uniform(0.04, 0.08))
        near, far, stop = near * scale, far * scale, stop * scale
        return cls(height, upper, lower, pace, near, far, stop, "right")

    @property
    def prefer(self) -> float:
        """Where in their band the user likes to walk (m): just inside its near edge."""
        return self.near + PREFER_INSIDE

    @property
    def trim_speed(self) -> float:
        """Eq. 18's neutral shoulder-hand distance for these arms (m)."""
        return math.hypot(self.upper_arm, self.lower_arm)

    def walk(self) -> Walk:
        return Walk(near=self.near, far=self.far, stop=self.stop)

    def record(self) -> dict[str, float | str]:
        return asdict(self)
