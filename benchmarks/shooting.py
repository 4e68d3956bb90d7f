"""Single against multiple shooting, on SLSQP and IPOPT, equal intervals and time-scaled, side by side.

Every row is one ``solve(problem, ControlGrid(p=P, time_scaling=TS), strategy, nlp=..., formulation=...,
starts="single")`` with the default strategy and, on path-constrained problems, the pointwise one;
every other argument at its default (IPOPT's Hessian "auto": exact on the sparse lifted NLP and up to
``EXACT_MAX_NZ`` decisions in single shooting), in its own subprocess with a time limit, cold
(nothing compiled before).  Problems: every zoo problem at its own P and the thesis examples teo,
rayleigh and crane at p = 20.  Recorded per row: the Solution's status, verified cost, wall seconds
of solve() (subprocess start excluded), NLP iterations and outer steps.

    python benchmarks/shooting.py --json benchmarks/results/shooting.json
    python benchmarks/shooting.py --only teo crane --json benchmarks/results/shooting.json
    python benchmarks/shooting.py --only teo rayleigh crane --p 100 --configs slsqp ipopt ipopt-ms \
        --json benchmarks/results/shooting_p100.json

With ``--only`` and an existing ``--json`` file the other problems' rows are kept.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from child import run_child  # noqa: E402
from machine import machine_info  # noqa: E402

EXAMPLES = ("teo", "rayleigh", "crane")
#: label -> (nlp, formulation)
CONFIGS = {"slsqp": ("'slsqp'", "single-shooting"), "slsqp-ms": ("'slsqp'", "multiple-shooting"),
           "ipopt": ("'ipopt'", "single-shooting"), "ipopt-ms": ("'ipopt'", "multiple-shooting")}
GRIDS = {"equal": False, "time-scaled": True}
STRATEGIES = ("default", "pointwise")   # "pointwise" runs on problems with continuous constraints only

CHILD = """
import json, time
from cpet import ControlGrid, solve, zoo, examples

name, P, strategy = {name!r}, {P}, {strategy!r}
problem = examples.get(name).factory() if name in {examples!r} else zoo.get(name).problem()
if strategy == "pointwise" and not problem.path:
    print(json.dumps({{"status": "SKIPPED"}}))
    raise SystemExit
start = time.perf_counter()
sol = solve(problem, ControlGrid(p=P, time_scaling={ts}), None if strategy == "default" else strategy, nlp={nlp},
            formulation={formulation!r}, starts="single")
seconds = time.perf_counter() - start
print(json.dumps({{"status": sol.status.name, "cost": float(sol.cost), "max_violation": float(sol.max_violation),
                  "seconds": seconds, "nit": int(sol.nit), "outer_steps": len(sol.outer), "nlp": sol.nlp}}))
"""


def problems() -> dict:
    from cpet import zoo

    out = {name: 20 for name in EXAMPLES}
    out.update({name: zoo.get(name).P for name in zoo.ZOO})
    return out


def run_one(name: str, P: int, strategy: str, config: str, ts: bool, limit: float) -> dict:
    nlp, formulation = CONFIGS[config]
    code = CHILD.format(name=name, P=P, strategy=strategy, examples=EXAMPLES, ts=ts, nlp=nlp, formulation=formulation)
    return run_child(code, limit)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", default=None, help="problem names (default: all)")
    ap.add_argument("--configs", nargs="*", default=list(CONFIGS))
    ap.add_argument("--grids", nargs="*", default=list(GRIDS))
    ap.add_argument("--strategies", nargs="*", default=list(STRATEGIES))
    ap.add_argument("--limit", type=float, default=120.0, help="seconds per solve before it is stopped")
    ap.add_argument("--p", type=int, default=None, help="the number of intervals of every problem (default: its own P)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--load", default="", help="how loaded the machine was during the run (stored with the results)")
    args = ap.parse_args(argv)
    sizes = problems() if args.p is None else {name: args.p for name in problems()}
    names = args.only or list(sizes)
    result = {"benchmark": "shooting", "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
              "machine": machine_info(), "settings": {
                  "call": "solve(problem, ControlGrid(p=P, time_scaling=TS), nlp=NLP, formulation=F, starts='single')",
                  "limit_seconds": args.limit, "isolation": "one subprocess per solve, cold", "load": args.load},
              "problems": {}}
    if args.json and args.only and os.path.exists(args.json):
        with open(args.json) as fh:
            result["problems"] = json.load(fh).get("problems", {})
    for name in names:
        rows = {}
        for strategy in args.strategies:
            for grid in args.grids:
                for config in args.configs:
                    r = run_one(name, sizes[name], strategy, config, GRIDS[grid], args.limit)
                    if r["status"] == "SKIPPED":
                        break
                    rows.setdefault(strategy, {}).setdefault(grid, {})[config] = r
                    print(f"{name:24s} {strategy:9s} {grid:12s} {config:9s} {r['status']:9s} "
                          f"{r.get('cost', float('nan')):.10g} {r.get('seconds', float('nan')):7.2f} s "
                          f"nit {r.get('nit', '-')}", flush=True)
        result["problems"][name] = {"P": sizes[name], "date": result["date"], "rows": rows}
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(result, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
