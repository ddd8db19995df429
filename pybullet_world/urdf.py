"""A small URDF writer: links of one primitive each, joints, and loading the text into pybullet."""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Shape:
    """One collision/visual primitive in its link's frame."""

    kind: str  # "box" (size = x, y, z), "cylinder"/"capsule" (radius, length along z), "sphere" (radius)
    size: tuple[float, ...]
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)


def rpy_from_matrix(r: NDArray[np.float64]) -> Vec3:
    """URDF roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix."""
    pitch = math.asin(max(-1.0, min(1.0, -float(r[2, 0]))))
    if abs(r[2, 0]) < 1.0 - 1e-12:
        roll = math.atan2(float(r[2, 1]), float(r[2, 2]))
        yaw = math.atan2(float(r[1, 0]), float(r[0, 0]))
    else:  # gimbal lock: put it all in yaw
        roll = 0.0
        yaw = math.atan2(-float(r[0, 1]), float(r[1, 1]))
    return (roll, pitch, yaw)


def _n(x: float) -> str:
    return repr(float(x))  # float(): a numpy scalar's repr is not a number


def _v(v: tuple[float, ...]) -> str:
    return " ".join(_n(x) for x in v)


def _geometry(s: Shape) -> str:
    if s.kind == "box":
        g = f'<box size="{_v(s.size)}"/>'
    elif s.kind in ("cylinder", "capsule"):
        g = f'<{s.kind} radius="{_n(s.size[0])}" length="{_n(s.size[1])}"/>'
    elif s.kind == "sphere":
        g = f'<sphere radius="{_n(s.size[0])}"/>'
    else:
        raise ValueError(f"unknown shape kind {s.kind!r}")
    return f'<origin xyz="{_v(s.xyz)}" rpy="{_v(s.rpy)}"/><geometry>{g}</geometry>'


def inertia_of(s: Shape, mass: float) -> Vec3:
    """Principal moments of a solid primitive about its own centre (axes of its frame)."""
    if s.kind == "box":
        x, y, z = s.size
        return (mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12)
    if s.kind == "sphere":
        i = 0.4 * mass * s.size[0] ** 2
        return (i, i, i)
    r, h = s.size[0], s.size[1] + (2 * s.size[0] if s.kind == "capsule" else 0.0)
    ixx = mass * (3 * r * r + h * h) / 12
    return (ixx, ixx, 0.5 * mass * r * r)


class Builder:
    """Collects the URDF text of links and joints, and each link's shapes as seen (for the ray caster).

    `collision` replaces a link's shapes in the physics only (e.g. a wheel that rolls as a ball)."""

    def __init__(self) -> None:
        self.parts: list[str] = []
        self.visuals: dict[str, list[Shape]] = {}

    def link(self, name: str, mass: float, shapes: list[Shape], com: Vec3 = (0.0, 0.0, 0.0),
             inertia: Vec3 | None = None, rgba: str = "0.7 0.7 0.7 1",
             collision: list[Shape] | None = None) -> None:
        if inertia is None:
            # A link without a shape (mass only) gets the inertia of a 2 cm ball.
            inertia = inertia_of(shapes[0] if shapes else Shape("sphere", (0.02,)), mass)
        body = [f'<link name="{name}"><inertial><origin xyz="{_v(com)}"/><mass value="{_n(mass)}"/>'
                f'<inertia ixx="{_n(inertia[0])}" iyy="{_n(inertia[1])}" izz="{_n(inertia[2])}" '
                f'ixy="0" ixz="0" iyz="0"/></inertial>']
        body += [f'<visual>{_geometry(s)}<material name="{name}"><color rgba="{rgba}"/></material></visual>'
                 for s in shapes]
        body += [f"<collision>{_geometry(s)}</collision>"
                 for s in (shapes if collision is None else collision)]
        body.append("</link>")
        self.parts.append("".join(body))
        self.visuals[name] = list(shapes)

    def joint(self, name: str, kind: str, parent: str, child: str, xyz: Vec3 = (0.0, 0.0, 0.0),
              rpy: Vec3 = (0.0, 0.0, 0.0), axis: Vec3 = (0.0, 0.0, 1.0),
              limits: tuple[float, float] | None = None) -> None:
        limit = ""
        if limits is not None:
            limit = f'<limit lower="{_n(limits[0])}" upper="{_n(limits[1])}" effort="100" velocity="100"/>'
        self.parts.append(f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
                          f'<child link="{child}"/><origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>'
                          f'<axis xyz="{_v(axis)}"/>{limit}</joint>')

    def load(self, client: int, name: str, position: Vec3, flags: int = 0) -> int:
        """Write the robot to a temporary file and load it (pybullet reads URDF only from files)."""
        import pybullet as p

        text = f'<?xml version="1.0"?>\n<robot name="{name}">\n{chr(10).join(self.parts)}\n</robot>\n'
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / f"{name}.urdf"
            path.write_text(text)
            return int(p.loadURDF(str(path), position, flags=flags, physicsClientId=client))
