"""The navigation's parameters: the robot description's [vfh], [localisation] and [waypoints] tables
(core/data/robot.toml), with its geometry (the robot's radius, the laser's mounting, the turn-rate limit)."""

from __future__ import annotations

from dataclasses import dataclass

from core.description import RobotDescription
from core.localisation import LocalisationParams
from core.vfh import VfhParams
from core.waypoints import Following


@dataclass(frozen=True)
class NavigationConfig:
    vfh: VfhParams
    localisation: LocalisationParams
    following: Following

    @classmethod
    def from_description(cls, desc: RobotDescription) -> NavigationConfig:
        """Raises core.config.ConfigError naming the description's file and the key."""
        n = desc.navigation
        return cls(VfhParams.from_section(n["vfh"], desc), LocalisationParams.from_section(n["localisation"]),
                   Following.from_section(n["waypoints"]))
