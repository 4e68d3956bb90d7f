"""IPOPT (exact Hessian, limited-memory) against SLSQP on the same problems, side by side.

Every row is one ``solve(problem, ControlGrid(p=P), nlp=..., starts="single")`` with every
other argument at its default (the exact penalty on path-constrained problems), in its own
subprocess with a time limit, cold (nothing compiled before).  The three backends of a
problem run one after the other.  Recorded per row: the Solution's status, verified cost,
wall seconds (solve() only, subprocess start excluded), NLP iterations, outer steps and the
NLP status of each outer step; per problem, the relative gap of each IPOPT row to SLSQP's cost
and its time ratio.

    python benchmarks/ipopt_path.py --json benchmarks/results/ipopt_path.json
    python benchmarks/ipopt_path.py --only hypersensitive --json benchmarks/results/ipopt_path.json

With ``--only`` and an existing ``--json`` file the other problems' rows are kept (each
problem records the date it was measured).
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

#: name -> (how the problem is built, P).  "cart" is the README's problem.
PROBLEMS = {
    "cart": ("readme", 10),
    "teo": ("example", 20),
    "bryson-denham-20": ("zoo:bryson-denham", 20),
    "bryson-denham-40": ("zoo:bryson-denham", 40),
    "hull-parameter": ("zoo:hull-parameter", 10),
    "brachistochrone": ("zoo:brachistochrone", 20),
    "van-der-pol": ("zoo:van-der-pol", 20),
    "van-der-pol-state": ("zoo:van-der-pol-state", 20),
    "hypersensitive": ("zoo:hypersensitive", 50),
}
BACKENDS = {"slsqp": "'slsqp'", "ipopt-exact": "IPOPT(hessian='exact')",
            "ipopt-limited-memory": "IPOPT(hessian='limited-memory')"}

CHILD = """
import json, time
import numpy as np
from cpet import ControlGrid, PathConstraint, Problem, solve, zoo, examples
from cpet.nlp import IPOPT

def readme_cart():
    return Problem(states=["position", "speed"], controls=["force"],
                   dynamics=lambda t, x, u, p: [x[1], u[0]], x0=[0.0, 0.0], T=2.0,
                   control_bounds=(-5.0, 5.0), running_cost=lambda t, x, u, p: u[0] ** 2,
                   terminal={{"position": 1.0, "speed": 0.0}},
                   path=[PathConstraint("speed_limit", lambda t, x, u, p: x[1] - 0.7)], name="cart")

kind, P = {kind!r}, {P}
if kind == "readme":
    problem = readme_cart()
elif kind == "example":
    problem = examples.get({name!r}).factory()
else:
    problem = zoo.get(kind.split(":", 1)[1]).problem()
start = time.perf_counter()
sol = solve(problem, ControlGrid(p=P), nlp={backend}, starts="single")
seconds = time.perf_counter() - start
print(json.dumps({{"status": sol.status.name, "cost": float(sol.cost), "max_violation": float(sol.max_violation),
                  "seconds": seconds, "nit": int(sol.nit), "outer_steps": len(sol.outer),
                  "nlp_statuses": [None if s.nlp_status is None else s.nlp_status.name for s in sol.outer],
                  "message": sol.message}}))
"""


def run_one(name: str, backend: str, limit: float) -> dict:
    kind, P = PROBLEMS[name]
    code = CHILD.format(kind=kind, P=P, name=name, backend=BACKENDS[backend])
    return run_child(code, limit)


def compare(rows: dict) -> dict:
    """Each IPOPT row's relative cost gap to SLSQP's and its time ratio (when both finished)."""
    ref = rows.get("slsqp", {})
    out = {}
    for b, r in rows.items():
        if b == "slsqp" or "cost" not in r or "cost" not in ref:
            continue
        out[b] = {"rel_gap_to_slsqp": (r["cost"] - ref["cost"]) / abs(ref["cost"]),
                  "time_ratio": r["seconds"] / ref["seconds"],
                  "same_value_1e-6": abs(r["cost"] - ref["cost"]) <= 1e-6 * abs(ref["cost"]),
                  "within_1.5x_time": r["seconds"] <= 1.5 * ref["seconds"]}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", default=None, help="problem names (default: all)")
    ap.add_argument("--backends", nargs="*", default=list(BACKENDS))
    ap.add_argument("--limit", type=float, default=240.0, help="seconds per solve before it is stopped")
    ap.add_argument("--json", default=None)
    ap.add_argument("--load", default="", help="how loaded the machine was during the run (stored with the results)")
    args = ap.parse_args(argv)
    names = args.only or list(PROBLEMS)
    result = {"benchmark": "ipopt_path", "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
              "machine": machine_info(), "settings": {
                  "call": "solve(problem, ControlGrid(p=P), nlp=backend, starts='single')",
                  "limit_seconds": args.limit, "isolation": "one subprocess per solve, cold",
                  "load": args.load},
              "problems": {}}
    if args.json and args.only and os.path.exists(args.json):
        with open(args.json) as fh:        # --only: the other problems' rows (with their dates) stay
            result["problems"] = json.load(fh).get("problems", {})
    for name in names:
        rows = {}
        for b in args.backends:
            rows[b] = run_one(name, b, args.limit)
            r = rows[b]
            print(f"{name:22s} {b:22s} {r['status']:14s} {r.get('cost', float('nan')):.10g} "
                  f"{r.get('seconds', float('nan')):.2f} s nit {r.get('nit', '-')}", flush=True)
        result["problems"][name] = {"P": PROBLEMS[name][1], "date": result["date"], "rows": rows,
                                    "against_slsqp": compare(rows)}
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(result, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
