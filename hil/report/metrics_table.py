"""The page's table: the scenario's own verdict (`SCENARIOS[name].evaluate`, the metrics each scenario
computes from its recording) when it has one, else the plain figures the page's figures show. Nothing is
judged here: a limit and a pass/fail come only from the scenario."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

from hil.report import distance
from hil.report.outputs import cycle_times, reasons, series
from hil.report.run_data import RunData, finished
from hil.scenarios import SCENARIOS
from hil.verdict import Metric


@dataclass
class Table:
    heading: str
    metrics: list[Metric] = field(default_factory=list)
    passed: bool | None = None  # the verdict, None when there is none
    notes: list[str] = field(default_factory=list)


def table(data: RunData) -> Table:
    scenario = SCENARIOS.get(data.scenario or "")
    if scenario is None:
        known = ", ".join(sorted(SCENARIOS))
        return Table("Figures of the run", plain(data),
                     notes=[f"the recorded scenario {data.scenario!r} is not one of {known}: no verdict"])
    if scenario.evaluate is None:
        return Table("Figures of the run", plain(data),
                     notes=[f"scenario {scenario.name} has no evaluation: no verdict; the page's figures"])
    try:
        with finished(data) as whole:
            ev = scenario.evaluate(whole)
    except Exception as exc:  # the page still shows the figures of a run its scenario cannot judge
        return Table("Figures of the run", plain(data),
                     notes=[f"scenario {scenario.name}'s evaluation failed: {type(exc).__name__}: {exc}"])
    verdict = "PASS" if ev.passed else f"FAIL ({', '.join(m.name for m in ev.failed)})"
    return Table(f"Verdict of {ev.scenario} (seed {ev.seed}): {verdict}", ev.metrics, ev.passed)


def plain(data: RunData) -> list[Metric]:
    """What the figures show, as numbers (reported, not judged)."""
    t, why = cycle_times(data), reasons(data)
    rows = [Metric("cycles", float(len(data.cycles)), "", note="/core/cycle messages")]
    if len(t):
        rows.append(Metric("cycles_span", float(t[-1] - t[0]), "s", note="first to last cycle"))
    for reason, n in sorted(Counter(r for r in why if r).items()):
        rows.append(Metric(f"gated_{reason}", 100.0 * n / len(why), "%", note="share of cycles"))
    rows.append(Metric("o_d_mean", distance.mean(series(data, "outputs", "o_d")), "m",
                       note="mean of the core's O_D over the cycles with a skeleton"))
    rows.append(Metric("distance_mean", distance.mean(distance.truth(data)[1]), "m",
                       note="mean of /truth/user's distance"))
    return rows
