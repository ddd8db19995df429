"""The paper's lab (sec. 4.2): room walls, four cylinders, 16 ceiling landmarks, a flat or rough floor.

Decisions: the room is 5 m x 6 m with the origin in a corner; the landmarks' 4 x 4 grid at 1 m spacing
spans the track's corners (1, 1.5)...(4, 4.5); the cylinders are 1 m tall; "rough" is a seeded field of
low strips (1-2 cm, like cable covers and thresholds) that the wheels and casters roll over.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

ROOM = (5.0, 6.0)  # m, x and y extent
WALL_HEIGHT = 2.5
WALL_THICKNESS = 0.1
CEILING = 2.5
CYLINDERS = ((2.0, 2.5), (2.0, 3.5), (3.5, 2.5), (3.5, 3.5))
CYLINDER_RADIUS = 0.25
CYLINDER_HEIGHT = 1.0
FLOOR_FRICTION = 1.0


@dataclass(frozen=True)
class Box:
    """An upright box turned by `yaw` about z: centre, half extents (m)."""

    center: tuple[float, float, float]
    half: tuple[float, float, float]
    yaw: float = 0.0


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder standing on the floor."""

    x: float
    y: float
    radius: float
    height: float


@dataclass(frozen=True)
class Landmark:
    id: int
    x: float
    y: float
    z: float


@dataclass
class Lab:
    """The fixed world as plain data (for the ray caster and the StarGazer) and its pybullet bodies."""

    floor: str  # "flat" or "rough"
    walls: list[Box] = field(default_factory=list)  # and the ceiling
    bumps: list[Box] = field(default_factory=list)
    cylinders: list[Cylinder] = field(default_factory=list)
    landmarks: list[Landmark] = field(default_factory=list)
    bodies: list[int] = field(default_factory=list)
    ceiling: float = CEILING

    @property
    def room(self) -> Box:
        """The room's inside, floor to ceiling: one box seen from within stands for floor, walls, ceiling."""
        return Box((ROOM[0] / 2, ROOM[1] / 2, self.ceiling / 2), (ROOM[0] / 2, ROOM[1] / 2, self.ceiling / 2))


def _box_body(client: int, box: Box) -> int:
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=box.half, physicsClientId=client)
    return int(p.createMultiBody(0.0, shape, -1, box.center, p.getQuaternionFromEuler((0.0, 0.0, box.yaw)),
                                 physicsClientId=client))


def _bumps(rng: np.random.Generator, count: int, clear: list[tuple[float, float, float]]) -> list[Box]:
    out: list[Box] = []
    while len(out) < count:
        h = float(rng.uniform(0.01, 0.02))
        centre = (float(rng.uniform(0.5, ROOM[0] - 0.5)), float(rng.uniform(0.5, ROOM[1] - 0.5)), h / 2)
        out.append(Box(centre,
                       (float(rng.uniform(0.15, 0.5)), float(rng.uniform(0.015, 0.05)), h / 2),
                       float(rng.uniform(0.0, math.pi))))
        # A bump under where a body starts would trap it: draw again.
        if any(math.dist(centre[:2], (x, y)) < r + out[-1].half[0] for x, y, r in clear):
            out.pop()
    return out


def build(client: int, floor: str = "flat", seed: int = 0, bumps: int = 60,
          clear: list[tuple[float, float, float]] | None = None) -> Lab:
    """The lab; a rough floor's bumps keep off the discs `clear` (x, y, radius) where bodies start."""
    if floor not in ("flat", "rough"):
        raise ValueError(f"floor must be 'flat' or 'rough', got {floor!r}")
    lab = Lab(floor)
    plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
    lab.bodies.append(p.createMultiBody(0.0, plane, -1, (0.0, 0.0, 0.0), physicsClientId=client))
    p.changeDynamics(lab.bodies[0], -1, lateralFriction=FLOOR_FRICTION, physicsClientId=client)
    w, d, t = ROOM[0], ROOM[1], WALL_THICKNESS
    lab.walls = [
        Box((w / 2, -t / 2, WALL_HEIGHT / 2), (w / 2 + t, t / 2, WALL_HEIGHT / 2)),
        Box((w / 2, d + t / 2, WALL_HEIGHT / 2), (w / 2 + t, t / 2, WALL_HEIGHT / 2)),
        Box((-t / 2, d / 2, WALL_HEIGHT / 2), (t / 2, d / 2, WALL_HEIGHT / 2)),
        Box((w + t / 2, d / 2, WALL_HEIGHT / 2), (t / 2, d / 2, WALL_HEIGHT / 2)),
        Box((w / 2, d / 2, CEILING + t / 2), (w / 2 + t, d / 2 + t, t / 2)),
    ]
    if floor == "rough":
        lab.bumps = _bumps(np.random.default_rng(seed), bumps, clear or [])
    for box in lab.walls + lab.bumps:
        body = _box_body(client, box)
        p.changeDynamics(body, -1, lateralFriction=FLOOR_FRICTION, physicsClientId=client)
        lab.bodies.append(body)
    for x, y in CYLINDERS:
        c = Cylinder(x, y, CYLINDER_RADIUS, CYLINDER_HEIGHT)
        shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=c.radius, height=c.height,
                                       physicsClientId=client)
        lab.bodies.append(p.createMultiBody(0.0, shape, -1, (x, y, c.height / 2), physicsClientId=client))
        lab.cylinders.append(c)
    grid = [(1.0 + i, 1.5 + j) for j in range(4) for i in range(4)]
    lab.landmarks = [Landmark(k + 1, x, y, CEILING) for k, (x, y) in enumerate(grid)]
    return lab
