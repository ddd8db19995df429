"""Timing helper shared by the benchmarks (reading the clock is what a benchmark is for)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def median_ms(fn: Callable[[], object], n: int = 20, warmup: int = 1) -> float:
    """Median wall time of `fn()` over n calls, in milliseconds, after `warmup` untimed calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def no_options(doc: str | None) -> None:
    """For a benchmark that takes no options: `--help` prints what it measures, anything else is refused."""
    import argparse

    fmt = argparse.RawDescriptionHelpFormatter
    argparse.ArgumentParser(description=doc, formatter_class=fmt).parse_args()
