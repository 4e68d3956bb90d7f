"""Sweep throughput on Dask: a 16-point sweep with 2 workers vs 1 worker, and Dask's per-task overhead.

    python benchmarks/sweep_throughput.py [--json FILE] [--points 16]

* speedup: wall time of the 16-point lq sweep (T × x0) with 1 worker process divided by
  the wall time with 2 (cluster startup excluded: each cluster is started, warmed up
  with one task per worker, then timed).  On 2 free cores expect close to 2×.
* concurrency: the 2-worker sweep's Σ task seconds / wall seconds (2.0 = both workers busy
  all the time), which stays meaningful when other processes load the machine.
* overhead: (wall time of the 1-worker sweep − wall time of a plain Python loop that
  builds, solves and saves the same points in this process) / points: what Dask, the
  transfer of the Solution and the client-side write cost per task.

Every solve compiles its problem (as a sweep task does), so both sides do the same work.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from distributed import Client, LocalCluster

from cpet import ControlGrid, solve
from cpet.examples import get
from cpet.sweep import point_name, points_from, sweep

GRID = ControlGrid(p=10, time_scaling=False)


def grid_of(n: int) -> dict:
    T = [1.0 + 0.25 * i for i in range(n // 2)]
    return {"T": T, "x0": [[1.0, 0.0], [0.0, 1.0]]}


def plain_loop(points, out: Path) -> float:
    ex = get("lq")
    start = time.perf_counter()
    for p in points:
        solve(ex.problem(**p), GRID, ex.strategy, ex.nlp, guess=ex.guess).save(out / f"{point_name(p)}.json")
    return time.perf_counter() - start


def dask_sweep(grid: dict, workers: int, out: Path) -> tuple[float, float]:
    """(wall seconds, sum of the tasks' own seconds) of the sweep on a fresh cluster."""
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            Client(cl) as c:
        c.wait_for_workers(workers)
        sweep("lq", {"T": [0.5 + 0.01 * i for i in range(workers)]}, out=out / "warmup",
              solve_kwargs={"grid": GRID}, client=c)  # imports cpet on every worker
        start = time.perf_counter()
        res = sweep("lq", grid, out=out / f"w{workers}", solve_kwargs={"grid": GRID}, client=c)
        seconds = time.perf_counter() - start
    assert res.ok, res.failed
    return seconds, sum(r["seconds"] for r in res.rows)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the numbers to this file")
    ap.add_argument("--points", type=int, default=16)
    args = ap.parse_args(argv)
    grid = grid_of(args.points)
    points = points_from(grid)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "loop").mkdir()
        loop = plain_loop(points, tmp / "loop")
        one, one_tasks = dask_sweep(grid, 1, tmp)
        two, two_tasks = dask_sweep(grid, 2, tmp)
    out = {
        "points": len(points), "cpus": os.cpu_count(), "load_average": os.getloadavg()[0],
        "plain_loop_s": loop, "dask_1_worker_s": one, "dask_2_workers_s": two,
        "speedup_2_vs_1": one / two, "per_task_solve_s": loop / len(points),
        "concurrency_2_workers": two_tasks / two,  # Σ task time / wall: 2.0 = both workers always busy
        "cpu_steal_note": "on a shared VM the speedup is bounded by the CPU actually granted; see load_average",
        "dask_overhead_per_task_s": (one - loop) / len(points),
    }
    print(json.dumps(out, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
