"""The navigation's parameters (core/data/navigation.toml) with the robot description's geometry."""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from core.config import Section
from core.description import RobotDescription
from core.description import load as load_description
from core.localisation import LocalisationParams
from core.vfh import VfhParams
from core.waypoints import WaypointParams

DEFAULT_PATH = Path(str(resources.files("core") / "data" / "navigation.toml"))


@dataclass(frozen=True)
class NavigationConfig:
    vfh: VfhParams
    localisation: LocalisationParams
    waypoints: WaypointParams

    @classmethod
    def load(cls, path: str | Path = DEFAULT_PATH,
             description: RobotDescription | None = None) -> NavigationConfig:
        top = Section.load(path)
        cfg = cls(VfhParams.from_section(top.table("vfh"), description or load_description()),
                  LocalisationParams.from_section(top.table("localisation")),
                  WaypointParams.from_section(top.table("waypoints")))
        top.finish()
        return cfg
