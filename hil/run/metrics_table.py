"""The verdict as a plain table, one metric a line. A stand-in: at the merge `lead-hil run` and the pytest
plugin take helper "scenarios"' one-screen hil.scenarios.summary.summary instead (same signature)."""

from __future__ import annotations

from hil.verdict import Evaluation

_MARK = {True: "pass", False: "FAIL", None: ""}


def summary(evaluation: Evaluation) -> str:
    rows = [(m.name, "-" if m.value is None else f"{m.value:.4g} {m.unit}".strip(), m.limit, _MARK[m.passed])
            for m in evaluation.metrics]
    widths = [max([len(h), *(len(r[i]) for r in rows)]) for i, h in enumerate(("metric", "value", "limit"))]
    lines = [f"{evaluation.scenario}, seed {evaluation.seed}: "
             + ("PASSED" if evaluation.passed else f"FAILED ({len(evaluation.failed)} of {len(rows)})")]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r[:3], widths, strict=True)) + "  " + r[3]
              for r in [("metric", "value", "limit", ""), *rows]]
    return "\n".join(line.rstrip() for line in lines)
