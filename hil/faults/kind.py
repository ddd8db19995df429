"""What a fault kind is: its name (`PLACE.WHAT`, e.g. `grip.release`), the target it acts on by default,
and its parameters, each read through core.config.Section so that a bad one names its key and file."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from core.config import Section


@dataclass(frozen=True)
class Param:
    """A number in [min, max], or (with `choices`) one of a few words."""

    name: str
    default: float | str
    min: float = 0.0
    max: float = 0.0
    choices: tuple[str, ...] = ()
    help: str = ""

    def read(self, sec: Section) -> float | str:
        if self.choices:
            return sec.text(self.name, str(self.default), choices=self.choices)
        return sec.number(self.name, float(self.default), min=self.min, max=self.max)


@dataclass(frozen=True)
class FaultKind:
    name: str
    help: str  # one line for `lead-hil list`
    targets: tuple[str, ...]  # what it may act on; the first is the default
    params: tuple[Param, ...] = field(default_factory=tuple)
    needs_duration: bool = False  # a state that lasts (an occlusion) rather than an event (a reset)

    def read_params(self, sec: Section) -> dict[str, float | str]:
        """The parameters of one fault of this kind (defaults filled in); unknown keys are refused."""
        return {p.name: p.read(sec) for p in self.params}

    def describe(self) -> str:
        params = ", ".join(f"{p.name}={p.default}" for p in self.params)
        return f"{self.name}: {self.help}" + (f" ({params})" if params else "")


def registry(*groups: Iterable[FaultKind]) -> dict[str, FaultKind]:
    """One table of the kinds that several modules declare (each device its own, the world its own)."""
    out: dict[str, FaultKind] = {}
    for kind in (k for g in groups for k in g):
        if kind.name in out:
            raise ValueError(f"fault kind {kind.name!r} is declared twice")
        out[kind.name] = kind
    return out
