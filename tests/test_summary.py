"""The one-screen summary of a verdict (hil.scenarios.summary): the header says pass or how many failed,
one row per metric with its value, limit and verdict."""

from __future__ import annotations

from hil.scenarios.summary import summary
from hil.verdict import Evaluation, Metric


def test_a_failed_verdict_names_its_failures_and_shows_every_metric() -> None:
    ev = Evaluation("paper-test-3", 7, [
        Metric("lap_1", 131.25, "s", "<= 120 s", False),
        Metric("distance_mean", 0.8101, "m", "0.80 +- 0.05 m", True, "/truth/user distance"),
        Metric("collisions", 0, "", "= 0", True),
        Metric("localisation_error_mean", None, "m", note="not judged: no /core/cycle navigation"),
        Metric("live_share", 87.5, "%"),
    ])
    lines = summary(ev).splitlines()
    assert lines[0] == "paper-test-3 (seed 7): FAIL (1 of 3 judged)"
    rows = {line.split()[0]: line for line in lines[2:]}
    assert rows["lap_1"].split()[1:6] == ["131.250", "s", "<=", "120", "s"] and "FAIL" in rows["lap_1"]
    assert "0.810 m" in rows["distance_mean"]
    assert rows["distance_mean"].endswith("/truth/user distance")
    assert rows["collisions"].split()[1] == "0" and "pass" in rows["collisions"]
    assert rows["localisation_error_mean"].split()[1] == "-"
    assert "FAIL" not in rows["live_share"] and "pass" not in rows["live_share"]
    assert len(lines) == 2 + 2 + len(ev.metrics)  # header, blank, column names and rule, the metrics


def test_a_passed_verdict_says_so() -> None:
    ev = Evaluation("walk", 0, [Metric("collisions", 0, "", "= 0", True), Metric("o_d_mean", 0.79, "m")])
    assert summary(ev).splitlines()[0] == "walk (seed 0): PASS"
