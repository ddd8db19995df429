"""The world's view of the robot description (pybullet_world.spec) is what core.description loads."""

from __future__ import annotations

import typing
from collections.abc import Sequence

from world_helpers import DESC

from pybullet_world import spec


def missing(obj: object, proto: type, path: str) -> list[str]:
    """Members of `proto` (recursively through its property types) that `obj` lacks."""
    out = []
    for name in dir(proto):
        member = getattr(proto, name)
        if name.startswith("_"):
            continue
        if not hasattr(obj, name):
            out.append(f"{path}.{name}")
            continue
        if isinstance(member, property):
            kind = typing.get_type_hints(member.fget, vars(spec))["return"]
            value = getattr(obj, name)
            if typing.get_origin(kind) is Sequence:
                (kind,) = typing.get_args(kind)
                out += [m for i, v in enumerate(value) for m in missing(v, kind, f"{path}.{name}[{i}]")]
            elif getattr(kind, "_is_protocol", False):
                out += missing(value, kind, f"{path}.{name}")
    return out


def test_the_loaded_description_has_everything_the_world_reads() -> None:
    assert missing(DESC, spec.Description, "desc") == []


def test_the_check_finds_a_missing_field() -> None:
    class Linkage:
        joints = (DESC.linkage.joints[0], object())
        imu = DESC.linkage.imu
        mount = DESC.linkage.mount

    class Partial:
        linkage = Linkage()

    found = missing(Partial(), spec.Description, "desc")
    assert "desc.kinect" in found
    assert "desc.linkage.joints[1].raw_from_theta" in found and "desc.linkage.joints[0].name" not in found
