"""The campaign's rows as one table: fault, scenario, seed, reaction seen, time to react, stop distance,
verdict."""

from __future__ import annotations

from collections.abc import Sequence

from hil.campaign.task import Row

HEAD = ("fault", "scenario", "seed", "reaction", "react s", "stop m", "speed m/s", "verdict")


def _f(v: float | None, digits: int = 3) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def table(rows: Sequence[Row]) -> str:
    body = [(r.cell.fault, r.cell.scenario, str(r.cell.seed), r.reaction or "none", _f(r.react_s),
             _f(r.stop_distance), _f(r.speed, 2), ("PASS " if r.passed else "FAIL ") + r.why) for r in rows]
    widths = [max(len(x) for x in col) for col in zip(HEAD, *body, strict=True)]
    lines = ["  ".join(x.ljust(w) for x, w in zip(line, widths, strict=True)).rstrip()
             for line in (HEAD, *body)]
    passed = sum(r.passed for r in rows)
    return "\n".join([*lines, f"{passed} of {len(rows)} runs safe"])
