"""A verdict on one screen: a table of the metrics (value, limit, pass/fail, note) under a line that says
whether the scenario passed; what `lead-hil run` prints at the end of a run."""

from __future__ import annotations

from hil.verdict import Evaluation, Metric

NOTE_WIDTH = 48  # characters of a metric's note shown (the table stays within a 110-column screen)


def value_text(m: Metric) -> str:
    """Counts (no unit) as integers, other figures to the millimetre, millisecond, 0.001 deg or %."""
    if m.value is None:
        return "-"
    if not m.unit:
        return f"{m.value:g}"
    return f"{m.value:.3f} {m.unit}"


def verdict_text(m: Metric) -> str:
    return {True: "pass", False: "FAIL", None: ""}[m.passed]


def _clip(text: str, width: int) -> str:
    return text if len(text) <= width else text[: width - 3] + "..."


def summary(evaluation: Evaluation) -> str:
    ms = evaluation.metrics
    judged = [m for m in ms if m.passed is not None]
    head = (f"{evaluation.scenario} (seed {evaluation.seed}): "
            + ("PASS" if evaluation.passed else f"FAIL ({len(evaluation.failed)} of {len(judged)} judged)"))
    rows = [("metric", "value", "limit", "verdict", "note")]
    rows += [(m.name, value_text(m), m.limit, verdict_text(m), _clip(m.note, NOTE_WIDTH)) for m in ms]
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = [head, ""]
    for i, r in enumerate(rows):
        lines.append("  ".join(c.ljust(w) for c, w in zip(r[:4], widths, strict=True)) + "  " + r[4])
        if i == 0:
            lines.append("  ".join("-" * w for w in widths) + "  " + "-" * 4)
    return "\n".join(line.rstrip() for line in lines)
