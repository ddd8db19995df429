"""A test's runs once it has ended: their files kept (moved to --hil-out's folder, or left in the test's
tmp_path if it failed) or removed, and what its failure report says of them."""

from __future__ import annotations

import shutil
from pathlib import Path

from hil.run.scenario_run import RunResult
from hil.scenarios.summary import summary

BESIDE = ".core.log", ".core.toml"  # a recording's companions, kept and moved with it


def settle(runs: list[RunResult], passed: bool, keep_in: Path | None) -> None:
    """Move every run's files to `keep_in` if given; else remove them if the test passed."""
    for result in runs:
        files = [result.mcap, *(result.mcap.with_suffix(s) for s in BESIDE)]
        if keep_in is not None:
            keep_in.mkdir(parents=True, exist_ok=True)
            for f in files:
                if f.exists():
                    shutil.move(f, keep_in / f.name)
            result.mcap = keep_in / result.mcap.name
        elif passed:
            for f in files:
                f.unlink(missing_ok=True)


def told(result: RunResult) -> str:
    """A run, for a failed test's report: its status, its files, its one-line errors, its verdict."""
    lines = [f"{result.scenario} seed {result.seed}: exit status {result.status}; recording {result.mcap}"
             + ("" if result.mcap.exists() else " (none: nothing was recorded)")]
    if result.core_log is not None:
        lines.append(f"the core's log: {result.mcap.with_suffix('.core.log')}")
    lines += result.problems
    if result.evaluation is not None:
        lines.append(summary(result.evaluation))
    return "\n".join(lines)
