"""The campaign on Dask's distributed scheduler: each cell a task (`task.run`: its own `lead-hil run`
process, ports and recording on the worker's machine), the rows gathered into one table. With no
scheduler's address, a local cluster of `workers` processes on loopback (what the tests use); with one
(`tcp://HOST:8786`, a `dask scheduler` with `dask worker`s that have this project installed), the cells
spread over its machines. `out` must then be a folder every worker can write (docs/safety.md)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from hil.campaign.matrix import Cell
from hil.campaign.task import Row, run


def run_on_cluster(cells: Sequence[Cell], out: Path, address: str | None = None,
                   workers: int = 2) -> list[Row]:
    from distributed import Client, LocalCluster  # the [cluster] extra: only the campaign's clusters need it

    cluster = None
    if address is None:
        # one thread per worker: a cell is a whole rig run (about a core of its own)
        cluster = LocalCluster(  # type: ignore[no-untyped-call]
            n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None)
        address = cluster.scheduler_address
    try:
        with Client(address) as client:  # type: ignore[no-untyped-call]
            futures = [client.submit(run, cell, out / cell.name, key=cell.name, pure=False) for cell in cells]
            return list(client.gather(futures))
    finally:
        if cluster is not None:
            cluster.close()
