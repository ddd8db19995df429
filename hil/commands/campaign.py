"""`lead-hil campaign`: the fault campaign (docs/safety.md): every fault kind on each scenario and seed,
each run judged against its safe reaction, then one table. `--slice`: the part CI runs. The runs go in
parallel, `--workers` at a time on this machine (each is its own `lead-hil run`), or on a Dask cluster
(`--dask tcp://HOST:8786`). Exit status 1 when a run was not safe."""

from __future__ import annotations

import argparse
import concurrent.futures
from pathlib import Path
from typing import Any

from hil import arguments
from hil.campaign import matrix
from hil.campaign.table import table
from hil.campaign.task import Row, run
from hil.run import exit_codes


def register(sub: Any) -> None:
    p = sub.add_parser("campaign", help="every fault on each scenario and seed, judged; one table",
                       description=__doc__, epilog=exit_codes.EPILOG)
    p.add_argument("--out", type=arguments.out_dir, default=Path("runs/campaign"),
                   help="folder of the runs' recordings (one folder per run)")
    p.add_argument("--seeds", type=int, default=2, help="seeds 0..N-1 of each scenario (default 2)")
    p.add_argument("--slice", action="store_true", help="only the part CI runs (one of each reaction)")
    p.add_argument("--workers", type=int, default=2, help="runs at a time on this machine (default 2)")
    p.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="a Dask scheduler (tcp://HOST:8786) to run the cells on; 'local': a local cluster")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    cells = matrix.ci_slice() if args.slice else matrix.full(seeds=tuple(range(args.seeds)))
    print(f"{len(cells)} runs", flush=True)
    rows: list[Row]
    if args.dask is not None:
        from hil.campaign.cluster import run_on_cluster
        rows = run_on_cluster(cells, args.out, None if args.dask == "local" else args.dask, args.workers)
    else:
        with concurrent.futures.ThreadPoolExecutor(args.workers) as pool:  # each run is its own process
            rows = list(pool.map(lambda c: run(c, args.out / c.name), cells))
    print(table(rows))
    return exit_codes.OK if all(r.passed for r in rows) else exit_codes.FAILED
