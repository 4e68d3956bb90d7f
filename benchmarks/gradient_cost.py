"""Cost of one value-and-gradient call against one forward simulation.

For each case: the Evaluator's ``values`` (forward sweep only) and
``values_and_jacobian`` (forward sweep + costate sweep, every functional and
its gradient) timed on the same z, per call and per RK step, and their ratio.
Cases: teo-free (2 states) with p = 20 and p = 200 at 20 RK4 steps per interval
(400 and 4000 steps), p = 200 at 2 steps per interval (400 steps, 10× the
decision variables of p = 20 on the same step count), and the crane (6 states,
4 continuous constraints) with the functionals of its exact-penalty strategy.

Each call is timed twice: through the Evaluator (CasADi's buffer interface, ``cpet.buffered``)
and as the plain Python call of the same compiled function (``fun(z, data, w)``, arguments and
results converted to and from DM), the difference being the per-call conversion cost.  The zoo
cases (``zoo:<name>``, at the zoo's P with its default strategy) show it on problems that solve in
a fraction of a second.

Timing: each figure is the minimum over 3 × ``--repeats`` batches of calls, the Evaluator's and
the plain call's batches alternating (the minimum is the least disturbed by other load on the
machine); the median over ``--repeats`` batches of the Evaluator's calls is recorded too.

    python benchmarks/gradient_cost.py --json benchmarks/results/gradient_cost.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from machine import machine_info  # noqa: E402

import cpet.evaluate as cev  # noqa: E402
from cpet import examples, zoo  # noqa: E402
from cpet.evaluate import Evaluator  # noqa: E402
from cpet.grid import ControlGrid  # noqa: E402
from cpet.strategies import strategy_from  # noqa: E402

CASES = [
    ("teo-free", 20, 20),
    ("teo-free", 200, 20),
    ("teo-free", 200, 2),
    ("crane", 20, 20),
    ("zoo:hull-parameter", 10, 20),
    ("zoo:bryson-denham", 20, 20),
    ("zoo:orbit-raising", 20, 20),
]


def time_call(fn, repeats: int = 7, min_batch_seconds: float = 0.05) -> tuple[float, float]:
    """(min, median) seconds per call over ``repeats`` batches."""
    fn()
    t0 = time.perf_counter()
    fn()
    one = max(time.perf_counter() - t0, 1e-7)
    k = max(1, int(min_batch_seconds / one))
    per = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(k):
            fn()
        per.append((time.perf_counter() - t0) / k)
    return min(per), statistics.median(per)


def time_pair(fa, fb, repeats: int = 7) -> tuple[float, float]:
    """Minimum seconds per call of ``fa`` and of ``fb``, their batches alternating (the same load on both)."""
    fa(), fb()
    t0 = time.perf_counter()
    fa()
    k = max(1, int(0.05 / max(time.perf_counter() - t0, 1e-7)))
    best = [np.inf, np.inf]
    for _ in range(repeats):
        for i, fn in enumerate((fa, fb)):
            t0 = time.perf_counter()
            for _ in range(k):
                fn()
            best[i] = min(best[i], (time.perf_counter() - t0) / k)
    return best[0], best[1]


def evaluator_for(name: str, p: int, steps: int, time_scaling: bool = True, codegen: bool = False):
    if name.startswith("zoo:"):
        entry = zoo.get(name[4:])
        problem, chosen, guess = entry.problem(), None, None
    else:
        ex = examples.get(name)
        problem, chosen, guess = ex.problem(), ex.strategy, ex.guess
    grid = ControlGrid(p=p, steps=steps, time_scaling=time_scaling)
    strat = strategy_from(chosen, problem)
    layout = grid.layout(problem, strat.n_extra)
    fs = strat.functionals(layout)
    getattr(cev, "clear_cache", cev._CACHE.clear)()
    t0 = time.perf_counter()
    ev = Evaluator(fs, codegen=codegen) if codegen else Evaluator(fs)
    build = time.perf_counter() - t0
    elo, ehi, eguess = strat.extra_bounds()
    z = layout.initial_guess(guess, extra=eguess)
    rng = np.random.default_rng(0)
    lb, ub = layout.bounds()
    span = np.where(np.isfinite(ub - lb), ub - lb, 1.0)
    z = np.clip(z + 0.05 * span * rng.uniform(-1, 1, z.size), lb, ub)
    z[layout.slices["extra"]] = eguess
    w = np.ones(fs.n_w) * 0.1
    return ev, z, w, build, layout


def measure(name: str, p: int, steps: int, repeats: int, codegen: bool = False) -> dict:
    ev, z, w, build, layout = evaluator_for(name, p, steps, codegen=codegen)
    N = p * steps
    _, fwd_med = time_call(lambda: ev.values(z, w), repeats)
    _, fj_med = time_call(lambda: ev.values_and_jacobian(z, w), repeats)
    F, J = ev.values_and_jacobian(z, w)
    fwd, plain_f = time_pair(lambda: ev.values(z, w), lambda: np.asarray(ev.function(z, ev.data, w)).reshape(-1),
                             3 * repeats)
    fj, plain_fj = time_pair(lambda: ev.values_and_jacobian(z, w),
                             lambda: tuple(np.asarray(r) for r in ev.function_and_jacobian(z, ev.data, w)), 3 * repeats)
    return {
        "problem": name, "p": p, "steps_per_interval": steps, "rk_steps": N,
        "states": layout.problem.n, "n_z": layout.n, "n_functionals": int(F.size), "codegen": codegen,
        "build_seconds": build,
        "forward_seconds": fwd, "gradient_seconds": fj,
        "forward_seconds_median": fwd_med, "gradient_seconds_median": fj_med,
        "forward_us_per_step": fwd / N * 1e6, "gradient_us_per_step": fj / N * 1e6,
        "ratio": fj / fwd,
        "forward_plain_seconds": plain_f, "gradient_plain_seconds": plain_fj,
    }


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--codegen", action="store_true", help="also measure the C-code-generated evaluator")
    args = ap.parse_args(argv)
    rows = []
    for name, p, steps in CASES:
        for cg in ((False, True) if args.codegen else (False,)):
            r = measure(name, p, steps, args.repeats, codegen=cg)
            rows.append(r)
            print(f"{name:9s} p={p:4d} steps={steps:3d} N={r['rk_steps']:5d} nz={r['n_z']:4d} nF={r['n_functionals']:2d} codegen={cg!s:5s} build {r['build_seconds']:.3f} s | "
                  f"F {r['forward_seconds'] * 1e6:8.0f} µs ({r['forward_us_per_step']:.3f}/step) | F+J {r['gradient_seconds'] * 1e6:8.0f} µs "
                  f"({r['gradient_us_per_step']:.3f}/step) | ratio {r['ratio']:.2f} | plain call F "
                  f"{r['forward_plain_seconds'] * 1e6:6.0f} µs, F+J {r['gradient_plain_seconds'] * 1e6:6.0f} µs", flush=True)
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w") as fh:
            json.dump({"benchmark": "gradient_cost", "machine": machine_info(), "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
