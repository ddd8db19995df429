"""The recorder with its time counted as the profile's "recorder" part (for the rig's bench)."""

from __future__ import annotations

from typing import Any

from hil.profile import Profile
from hil.recorder import Recorder


class TimedRecorder(Recorder):
    def __init__(self, output: Any, profile: Profile, **kwargs: Any) -> None:
        super().__init__(output, **kwargs)
        self.profile = profile

    def serial(self, *args: Any, **kwargs: Any) -> None:
        with self.profile.part("recorder"):
            super().serial(*args, **kwargs)

    def can(self, *args: Any, **kwargs: Any) -> None:
        with self.profile.part("recorder"):
            super().can(*args, **kwargs)

    def _pb(self, *args: Any, **kwargs: Any) -> None:
        with self.profile.part("recorder"):
            super()._pb(*args, **kwargs)

    def json(self, *args: Any, **kwargs: Any) -> None:
        with self.profile.part("recorder"):
            super().json(*args, **kwargs)
