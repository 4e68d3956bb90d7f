"""How cpet's cost grows: with the number of control intervals p and with the number of states n.

* p = 20 … 640 on teo-free (2 states; 4 RK4 steps per interval, so the grid
  length N = 4p grows with p): build seconds, one forward sweep, one
  value-and-gradient call (per call and per RK step), and one solve on
  each NLP path: IPOPT with the exact Hessian, IPOPT with its limited-memory
  Hessian, IPOPT with the exact Hessian on the multiple-shooting lift
  (``cpet.shooting``: block-sparse), and SLSQP up to ``--slsqp-max-p`` (its
  dense QP grows like p³).
* n = 2 … 64 on a family of random stable nonlinear systems constructed here:

      ẋ = A x − 0.1 x³ + B u,   A = −I + 0.5 (S − Sᵀ)/2 + 0.2 N,

  S and N random on a ring (each state coupled to its two neighbours and
  one random state, so A has about 4n entries), B random n × 2,
  cost ∫ xᵀx + 0.1 uᵀu dt, x(0) random, T = 2, p = 20, 20 RK4 steps per interval,
  |u| ≤ 3.  The −I and the skew part keep it stable; −0.1 x³ makes it nonlinear.
  Solved by SLSQP and by IPOPT with the exact Hessian, single and multiple shooting.

The growth exponents k of seconds ≈ c·pᵏ (and c·nᵏ) are least-squares fits in
log–log over the rows (``growth``).

    python benchmarks/scaling.py --json benchmarks/results/scaling.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from gradient_cost import time_call  # noqa: E402
from machine import machine_info  # noqa: E402

import cpet.evaluate as cev  # noqa: E402
from cpet import examples  # noqa: E402
from cpet.evaluate import Evaluator  # noqa: E402
from cpet.grid import ControlGrid  # noqa: E402
from cpet.nlp import IPOPT  # noqa: E402
from cpet.problem import Problem  # noqa: E402
from cpet.solve import solve  # noqa: E402
from cpet.strategies import strategy_from  # noqa: E402


def random_system(n: int, seed: int = 0) -> Problem:
    """A random stable nonlinear system with n states and 2 controls (see the module docstring)."""
    rng = np.random.default_rng(seed)
    A = -np.eye(n)
    for i in range(n):
        for j in {(i + 1) % n, int(rng.integers(n))} - {i}:
            s = 0.5 * rng.normal()
            A[i, j] += 0.5 * s
            A[j, i] -= 0.5 * s
            A[i, j] += 0.2 * rng.normal() / np.sqrt(n)
    B = rng.normal(size=(n, 2))
    rows = [np.nonzero(A[i])[0] for i in range(n)]

    def f(t, x, u, p):
        # sparse A x written row by row, so the traced graph has ~4n products, not n²
        ax = [sum(A[i, j] * x[j] for j in rows[i]) for i in range(n)]
        return [ax[i] - 0.1 * x[i] ** 3 + B[i, 0] * u[0] + B[i, 1] * u[1] for i in range(n)]

    return Problem(
        states=n, controls=2, dynamics=f, x0=rng.uniform(-1, 1, n), T=2.0,
        control_bounds=(-3.0, 3.0),
        running_cost=lambda t, x, u, p: x @ x + 0.1 * (u @ u),
        name=f"random-stable-{n}",
    )


SOLVERS = {"ipopt": IPOPT(hessian="exact"), "ipopt_lm": IPOPT(hessian="limited-memory"), "slsqp": "slsqp",
           "ipopt_ms": IPOPT(hessian="exact")}
"""The NLP paths timed: IPOPT exact Hessian, IPOPT limited-memory, SLSQP (single shooting), and IPOPT
exact Hessian on the multiple-shooting lift (``ipopt_ms``)."""
FORMULATION = {"ipopt_ms": "multiple-shooting"}
"""The formulation of each path (single shooting where not named)."""


def growth(rows: list[dict], x_key: str, y_of) -> float | None:
    """Least-squares slope k of log y = k log x + c over the rows that have y (None below 2 rows)."""
    pts = [(r[x_key], y_of(r)) for r in rows]
    pts = [(x, y) for x, y in pts if y is not None and y > 0]
    if len(pts) < 2:
        return None
    lx, ly = np.log([x for x, _ in pts]), np.log([y for _, y in pts])
    return float(np.polyfit(lx, ly, 1)[0])


def _evaluator(problem, grid):
    strat = strategy_from(None, problem)
    layout = grid.layout(problem, strat.n_extra)
    fs = strat.functionals(layout)
    cev.clear_cache()
    t0 = time.perf_counter()
    ev = Evaluator(fs)
    z = layout.initial_guess(0.3)
    z = z + 0.01 * np.random.default_rng(0).uniform(-1, 1, z.size)
    lb, ub = layout.bounds()
    z, w = np.clip(z, lb, ub), np.zeros(fs.n_w)
    ev.values_and_jacobian(z, w)   # the build includes the sweep's Jacobian (built on the first request)
    build = time.perf_counter() - t0
    return ev, z, w, build, layout


def _row(problem, grid, solvers, repeats) -> dict:
    ev, z, w, build, layout = _evaluator(problem, grid)
    N = grid.p * grid.steps
    fwd, _ = time_call(lambda: ev.values(z, w), repeats)
    fj, _ = time_call(lambda: ev.values_and_jacobian(z, w), repeats)
    row = {
        "problem": problem.name, "states": problem.n, "p": grid.p, "rk_steps": N, "n_z": layout.n,
        "build_seconds": build, "forward_seconds": fwd, "gradient_seconds": fj,
        "forward_us_per_step": fwd / N * 1e6, "gradient_us_per_step": fj / N * 1e6, "ratio": fj / fwd,
    }
    for name in solvers:
        cev.clear_cache()
        t0 = time.perf_counter()
        sol = solve(problem, grid, None, SOLVERS[name], guess=0.3, formulation=FORMULATION.get(name, "single-shooting"))
        row[f"solve_{name}"] = {
            "seconds": time.perf_counter() - t0, "build": sol.timing.build, "nlp_solve": sol.timing.solve,
            "nit": int(sol.nit), "cost": float(sol.cost), "max_violation": float(sol.max_violation), "success": bool(sol.success),
        }
    return row


def _print(row: dict) -> None:
    solves = "  ".join(f"{k[6:]} {v['seconds']:.2f} s ({v['nit']} it)" for k, v in row.items() if k.startswith("solve_"))
    print(f"{row['problem']:18s} n={row['states']:3d} p={row['p']:4d} N={row['rk_steps']:5d} build {row['build_seconds']:6.2f} s  "
          f"F {row['forward_us_per_step']:.3f} µs/step  F+J {row['gradient_us_per_step']:.3f} µs/step  ratio {row['ratio']:.2f}  {solves}", flush=True)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--p", type=int, nargs="*", default=[20, 40, 80, 160, 320, 640])
    ap.add_argument("--n", type=int, nargs="*", default=[2, 4, 8, 16, 32, 64])
    ap.add_argument("--slsqp-max-p", type=int, default=160)
    args = ap.parse_args(argv)
    pb = examples.get("teo-free").problem()
    by_p, by_n = [], []
    for p in args.p:
        solvers = ["ipopt", "ipopt_lm", "ipopt_ms"] + (["slsqp"] if p <= args.slsqp_max_p else [])
        row = _row(pb, ControlGrid(p=p, steps=4, time_scaling=False), solvers, args.repeats)
        by_p.append(row)
        _print(row)
    for n in args.n:
        row = _row(random_system(n), ControlGrid(p=20, steps=20, time_scaling=False), ["ipopt", "ipopt_ms", "slsqp"], args.repeats)
        by_n.append(row)
        _print(row)
    doc = {"benchmark": "scaling", "machine": machine_info(), "by_p": by_p, "by_states": by_n,
           "growth": {axis: {col: growth(rows, x, lambda r, c=col: (r.get(c) or {}).get("seconds") if c.startswith("solve_") else r.get(c))
                             for col in ("build_seconds", "gradient_seconds", "solve_ipopt", "solve_ipopt_lm", "solve_ipopt_ms",
                                         "solve_slsqp")}
                      for axis, rows, x in (("p", by_p, "p"), ("states", by_n, "states"))}}
    print(json.dumps(doc["growth"], indent=1))
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w") as fh:
            json.dump(doc, fh, indent=1)


if __name__ == "__main__":
    main()
