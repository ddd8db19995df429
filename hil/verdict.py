"""A scenario's verdict: its metrics, each computed from the recording, with the limit it must meet.

`Metric.passed` is None for a figure that is reported but judged by nothing (e.g. the share of cycles
gated); a scenario passes when no metric has failed."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Metric:
    name: str  # a short key, e.g. "distance_mean"
    value: float | None  # None: the recording holds nothing to compute it from
    unit: str  # "m", "s", "%", "" (a count)
    limit: str = ""  # what it must meet, as a person reads it: "<= 120 s", "0.80 +- 0.05 m"
    passed: bool | None = None  # None: reported, not judged
    note: str = ""  # where it comes from, or why it is None


@dataclass(frozen=True)
class Evaluation:
    scenario: str
    seed: int
    metrics: list[Metric] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return all(m.passed is not False for m in self.metrics)

    @property
    def failed(self) -> list[Metric]:
        return [m for m in self.metrics if m.passed is False]
