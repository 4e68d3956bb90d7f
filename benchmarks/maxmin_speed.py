"""Maxmin pipelines side by side: the bisection from every start against the epigraph-first pipeline.

    python benchmarks/maxmin_speed.py [--examples robot-one-obstacle ...] [--methods bisection epigraph-first]
                                      [--out benchmarks/results/maxmin_speed.json]

Each example's MaxMin is built once (robot examples solve T* then) outside the timings; each
method then runs ``solve_maxmin`` with the example's own plan and grid, ``MaxminPlan.method`` set,
after the compiled structures are forgotten (``cpet.evaluate.clear_cache``), so both pay their
builds.  Recorded per run: δ, status, the proven bracket, max violation, CPU and wall seconds,
the per-start rows and the other parts' numbers (``MaxminRun.resumed``); with the machine and
its load average at the start and the end (seconds under load are several times an idle machine's).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import replace
from datetime import date
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import machine_info  # noqa: E402

from cpet.evaluate import clear_cache  # noqa: E402
from cpet.examples import get  # noqa: E402
from cpet.maxmin import METHODS, solve_maxmin  # noqa: E402


def run(name: str, method: str, mm) -> dict:
    """One solve_maxmin of example ``name`` with ``method``; its numbers."""
    ex = get(name)
    plan = replace(ex.maxmin(ex.options), method=method)
    clear_cache()
    cpu, wall = time.process_time(), time.perf_counter()
    out = solve_maxmin(mm, ex.grid_for(None, ex.options), plan, ex.nlp)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    sol = out.solution
    return {"example": name, "method": method, "delta": sol.cost, "status": sol.status.name,
            "bracket": list(sol.maxmin.bracket) if sol.maxmin.bracket else None, "max_violation": sol.max_violation,
            "cpu_seconds": cpu, "wall_seconds": wall, "starts": list(out.starts), "parts": dict(out.resumed)}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", nargs="+", default=["robot-one-obstacle"])
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "maxmin_speed.json"))
    args = ap.parse_args(argv)
    load_start = list(os.getloadavg())
    rows = []
    for name in args.examples:
        ex = get(name)
        mm = ex.problem()
        for method in args.methods:
            row = run(name, method, mm)
            print(f"{name:22s} {method:15s} δ = {row['delta']:.10g}  {row['status']:9s} "
                  f"cpu {row['cpu_seconds']:7.1f} s  wall {row['wall_seconds']:7.1f} s", flush=True)
            rows.append(row)
    info = machine_info()
    info["load_average_start"], info["load_average_end"] = load_start, info.pop("load_average")
    record = {"measured": date.today().isoformat(), "machine": info, "command": "python benchmarks/maxmin_speed.py "
              + " ".join(argv if argv is not None else sys.argv[1:]), "runs": rows}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(record, indent=1, default=float))
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
