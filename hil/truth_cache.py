"""The world's truth at the last physics step, each getter computed at most once per step (a device's
truth adapter asks for what it senses; the laser's rays and a depth image only when one is due)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from hil.profile import Profile
from hil.recording.writer import Records


class TruthCache:
    def __init__(self, world: Any, profile: Profile, recorder: Records) -> None:
        self.world, self.profile, self.recorder = world, profile, recorder
        self._t = -1.0
        self._memo: dict[Any, Any] = {}

    def get(self, key: Any, compute: Callable[[], Any], part: str = "truth") -> Any:
        if self._t != self.world.t:
            self._t, self._memo = self.world.t, {}
        if key not in self._memo:
            with self.profile.part(part):
                self._memo[key] = compute()
        return self._memo[key]
