"""A scenario x seed matrix under pytest-xdist: the throughput of N workers against 1.

The matrix is a user's test file (the pytest plugin's hil_run, docs/pytest-plugin.md): `walk` with the
core, --seeds seeds of --duration s of world time each, every run asserted to pass. It is run with
`pytest -n W` for each of --workers (each W a fresh session: its workers start, import and load numba's
kernels from the cache, as in CI), and the bench prints the wall time, the runs per minute and their
ratio to the first W's. The machine is shared: the load average before and after each session is
printed with it (quote them with the figures). The target on a 2-core machine: 2 workers >= 1.7 x 1.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hil.child_env import checkout_env

MATRIX = """
import pytest


@pytest.mark.parametrize("seed", range({seeds}))
def test_walk(hil_run, seed):
    run = hil_run("walk", seed=seed, duration={duration})
    assert run.passed, run
"""
# the plugin by module, installed (entry point "hil") or not
PLUGIN = ["-p", "no:hil", "-p", "hil.pytest_plugin", "-p", "no:cacheprovider"]


def _load() -> str:
    return "/".join(f"{x:.1f}" for x in os.getloadavg())


def session(folder: Path, workers: int, runs: int) -> float:
    """Wall time of one `pytest -n workers` session over the matrix (every run must pass)."""
    argv = [sys.executable, "-m", "pytest", "-q", *PLUGIN, "-n", str(workers), f"--basetemp={folder / 'tmp'}",
            str(folder / "test_matrix.py")]
    t0 = time.perf_counter()
    done = subprocess.run(argv, cwd=folder, capture_output=True, text=True, env=checkout_env())
    wall = time.perf_counter() - t0
    if done.returncode != 0 or f"{runs} passed" not in done.stdout:
        raise SystemExit(f"bench_xdist: the matrix failed with -n {workers} (exit status "
                         f"{done.returncode}):\n{done.stdout[-3000:]}{done.stderr[-2000:]}")
    return wall


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=4, help="seeds in the matrix (default 4)")
    p.add_argument("--duration", type=float, default=6.0, help="s of world time per run (default 6)")
    p.add_argument("--workers", default="1,2", help="xdist worker counts, comma separated (default 1,2)")
    args = p.parse_args()
    try:
        import xdist  # noqa: F401  (pytest-xdist: the dev extra)
    except ImportError:
        raise SystemExit("bench_xdist: pytest-xdist is not installed (pip install -e '.[dev]')") from None
    counts = [int(w) for w in args.workers.split(",")]
    print(f"matrix: walk x {args.seeds} seeds, {args.duration:g} s of world time each, the core attached; "
          f"{os.cpu_count()} cores")
    first = None
    with tempfile.TemporaryDirectory(prefix="bench-xdist-") as tmp:
        folder = Path(tmp)
        (folder / "test_matrix.py").write_text(MATRIX.format(seeds=args.seeds, duration=args.duration))
        for w in counts:
            before = _load()
            wall = session(folder, w, args.seeds)
            rate = args.seeds / wall * 60.0
            first = first or rate
            print(f"-n {w}: {wall:6.1f} s wall, {rate:5.2f} runs/min, {rate / first:4.2f} x -n {counts[0]} "
                  f"(load average before {before}, after {_load()})", flush=True)


if __name__ == "__main__":
    main()
