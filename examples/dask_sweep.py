"""A sweep's runs spread over a Dask cluster, gathered into the `results.csv` `koparka sweep` writes.

    python examples/dask_sweep.py sweeps/restitution.toml --out results/         # a LocalCluster of two workers
    python examples/dask_sweep.py sweeps/restitution.toml --scheduler tcp://host:8786 --out results/

Each worker runs `koparka.run` on the runs it is handed, exactly as `koparka sweep` runs them (the
run's base scene with the sweep's overrides and the run's axis values), and formats the run's row
with the sweep's own `SweepPlan.row`; the client writes the rows with `SweepPlan.write_csv`. The
file is byte for byte the one `koparka sweep SWEEP --out DIR` writes as `DIR/results.csv`, whatever
the number of workers or the order the runs finish in. Every worker needs the package
(`pip install ./python`) and the sweep's files at the same paths (a shared folder).

A Dask worker runs tasks on threads: koparka releases the GIL while it runs, so each thread of a
worker takes a core of its own.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List

import koparka


def run_one(plan: koparka.SweepPlan, index: int) -> List[str]:
    """Run `index` of the sweep, as `koparka sweep` runs it: its row of cells, or its error's."""
    r = plan.runs[index]
    try:
        return plan.row(index, koparka.run(r.scene, set=r.overrides))
    except koparka.KoparkaError as e:
        # A run that cannot be set up, or that fails, is a row with its message, as in the sweep.
        return plan.row(index, error=e)


def sweep_on(client, plan: koparka.SweepPlan) -> List[List[str]]:
    """Every run of `plan` on the cluster `client` talks to; the rows in run order."""
    # The plan goes to the cluster once (pickled as its path, read again on each worker).
    shared = client.scatter(plan, broadcast=True)
    futures = client.map(run_one, [shared] * len(plan), [r.index for r in plan.runs], pure=False)
    return client.gather(futures)


def main(argv: List[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("sweep", help="the sweep file (TOML)")
    p.add_argument("--out", required=True, help="where results.csv goes (made when its parent exists)")
    p.add_argument("--scheduler", help="a running scheduler's address (tcp://host:8786); without it, a LocalCluster")
    p.add_argument("--workers", type=int, default=2, help="the LocalCluster's workers (default 2)")
    a = p.parse_args(argv)
    from dask.distributed import Client, LocalCluster

    plan = koparka.SweepPlan(a.sweep)
    out = Path(a.out)
    out.mkdir(exist_ok=True)
    if a.scheduler:
        client = Client(a.scheduler)
        cluster = None
    else:
        cluster = LocalCluster(n_workers=a.workers, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        rows = sweep_on(client, plan)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    plan.write_csv(out / "results.csv", rows)
    failed = sum(1 for r in rows if r[-1])
    print(out / "results.csv")
    print(f"{len(rows)} runs, {failed} could not be set up or failed")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
