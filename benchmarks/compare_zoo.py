"""cpet against CasADi + IPOPT collocation on every problem of the zoo, side by side in one run.

For each zoo problem, at the zoo's P, four rows run alternately ``--runs`` times (median
reported), every run cold (cpet's structure cache cleared, CasADi's NLP rebuilt):

* ``cpet equal``   ``solve(problem, ControlGrid(p=P, time_scaling=False))``: P equal
  intervals, one constant control per interval — the parameterization of the baseline;
* ``cpet default`` ``solve(problem, ControlGrid(p=P))``: what a user gets (time scaling on,
  the start pipeline, its cold start in a second thread beside the others: ``Starts.parallel``);
* ``cpet default, sequential`` the same with ``Starts(parallel=False)``: every start on one core,
  as CasADi's three starts run;
* ``casadi``       the zoo's independent CasADi statement (``zoo_reference.SPECS``), Radau
  collocation of degree 3 of the same piecewise-constant control, IPOPT with the exact
  Hessian, on the coarsest mesh whose re-simulated control passes at 1e-6: n_sub = 1, 2, 4, …
  elements per control interval, the first whose DOP853 re-simulation
  (``zoo_reference.resimulate``) has path violation and terminal error ≤ 1e-6 (the mesh
  search itself is not timed);
* ``casadi time-scaled`` the same statement on cpet's default parameterization: the P
  interval durations are decisions (≥ 0, summing to T), and the three ordered starts of
  cpet's pipeline run — the time-scaled NLP from the first guess, the equal-interval NLP,
  the time-scaled NLP warm from the equal-interval solution — each on its own coarsest
  passing mesh; the lowest re-simulated cost among the passing starts is kept, and the time
  is the three solves' sum (``run_casadi_ts``).  ``ratio_default_ts`` compares the default
  solve with this row: the same parameterization and the same starts.

Times are wall seconds of the whole call (cpet's rows also record CPU seconds, both threads): cpet's build + solve + verify(); CasADi's
transcription + ``nlpsol`` + solve (its re-simulation, which cpet's verify() corresponds to,
is not counted).  Objectives are the re-simulated (verified) ones.

    python benchmarks/compare_zoo.py --json benchmarks/results/compare_zoo.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import zoo_reference as zr  # noqa: E402
from compare_casadi import _cold  # noqa: E402
from machine import machine_info  # noqa: E402

from cpet import zoo  # noqa: E402
from cpet.grid import ControlGrid  # noqa: E402
from cpet.solve import solve  # noqa: E402
from cpet.starts import Starts  # noqa: E402

PASS_TOL = 1e-6
N_SUB_MAX = 64
PASSING = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def run_cpet(name: str, time_scaling: bool, parallel: bool = True) -> dict:
    entry = zoo.get(name)
    problem = entry.problem()
    _cold()
    start, cpu = time.perf_counter(), time.process_time()
    sol = solve(problem, ControlGrid(p=entry.P, time_scaling=time_scaling), starts=Starts(parallel=parallel))
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return {"seconds": wall, "cpu_seconds": cpu, "objective": float(sol.cost), "max_violation": float(sol.max_violation),
            "status": sol.status.name, "nit": int(sol.nit)}


def run_casadi(name: str, n_sub: int) -> dict:
    spec = zr.SPECS[name]
    start = time.perf_counter()
    res = zr.solve_once(spec, spec.P, n_sub, zr.first_guess(spec, spec.P))
    wall = time.perf_counter() - start
    check = zr.resimulate(spec, res["U"], res["T"], res["p"])
    return {"seconds": wall, "objective": check["resimulated_cost"], "collocation_objective": res["objective"],
            "max_violation": max(check["max_violation"], check["terminal_error"]), "status": res["status"],
            "nit": res["iterations"], "n_sub": n_sub}


def _casadi_start(spec, n_sub: int, guess: dict, time_scaled: bool) -> dict:
    """One collocation solve, timed (transcription + nlpsol + solve), and its re-simulation (not timed)."""
    start = time.perf_counter()
    res = zr.solve_once(spec, spec.P, n_sub, guess, time_scaled=time_scaled)
    wall = time.perf_counter() - start
    check = zr.resimulate(spec, res["U"], res["T"], res["p"], res["d"] if time_scaled else None)
    out = {"seconds": wall, "objective": check["resimulated_cost"], "status": res["status"], "n_sub": n_sub,
           "max_violation": max(check["max_violation"], check["terminal_error"]), "nit": res["iterations"],
           "guess": res["guess"]}
    return {**out, "passed": _passes(out)}


def run_casadi_ts(name: str, meshes: dict) -> dict:
    """CasADi on cpet's default parameterization with cpet's three ordered starts (``cpet.starts``):
    the time-scaled collocation NLP (interval durations free) from the first guess, the equal-interval
    NLP from it, and the time-scaled NLP warm from the equal-interval solution, each on its own
    coarsest passing mesh (``ts_meshes``); the lowest re-simulated cost among the starts that pass at
    PASS_TOL is kept, and the time is that of all three."""
    spec = zr.SPECS[name]
    first = zr.first_guess(spec, spec.P)
    cold = _casadi_start(spec, meshes["cold"], first, True)
    equal = _casadi_start(spec, meshes["equal"], first, False)
    warm = _casadi_start(spec, meshes["warm"], equal["guess"], True)
    starts = {"cold": cold, "equal": equal, "warm": warm}
    passing = {label: r for label, r in starts.items() if r["passed"]}
    label = min(passing, key=lambda lab: passing[lab]["objective"]) if passing else "warm"
    best = starts[label]
    return {"seconds": sum(r["seconds"] for r in starts.values()), "objective": best["objective"],
            "max_violation": best["max_violation"], "status": best["status"] if passing else "no start passed",
            "nit": sum(r["nit"] for r in starts.values()), "n_sub": meshes, "chosen": label,
            "starts": {lab: {k: r[k] for k in ("seconds", "objective", "max_violation", "status", "nit")}
                       for lab, r in starts.items()}}


def ts_meshes(name: str) -> dict:
    """Each start's coarsest passing mesh (``coarsest``); the warm start from the equal-interval
    solution on that start's own mesh."""
    spec = zr.SPECS[name]
    first = zr.first_guess(spec, spec.P)
    n_cold, _ = coarsest(lambda n_sub: _casadi_start(spec, n_sub, first, True))
    n_equal, equal = coarsest(lambda n_sub: _casadi_start(spec, n_sub, first, False))
    n_warm, _ = coarsest(lambda n_sub: _casadi_start(spec, n_sub, equal["guess"], True))
    return {"cold": n_cold, "equal": n_equal, "warm": n_warm}


def _passes(r: dict) -> bool:
    return r["status"] in PASSING and r["max_violation"] <= PASS_TOL


def coarsest(run_at, tried: list | None = None) -> tuple[int, dict]:
    """The smallest n_sub (1, 2, 4, … up to N_SUB_MAX) whose solve ``run_at(n_sub)`` passes at PASS_TOL,
    and that solve; each solve's summary is appended to ``tried``."""
    n_sub = 1
    while True:
        r = run_at(n_sub)
        if tried is not None:
            tried.append({k: r[k] for k in ("n_sub", "objective", "max_violation", "status", "seconds")})
        if _passes(r) or 2 * n_sub > N_SUB_MAX:
            return n_sub, r
        n_sub *= 2


def coarsest_mesh(name: str) -> tuple[int, list]:
    """The smallest n_sub whose re-simulated equal-interval control passes at PASS_TOL, and the solves tried."""
    tried: list = []
    n_sub, _ = coarsest(lambda n: run_casadi(name, n), tried)
    return n_sub, tried


def _median(runs: list[dict]) -> dict:
    med = dict(sorted(runs, key=lambda r: r["seconds"])[len(runs) // 2])
    med["seconds_all"] = [r["seconds"] for r in runs]
    med["seconds"] = statistics.median(med["seconds_all"])
    return med


def compare(names, runs: int) -> list[dict]:
    rows = []
    for name in names:
        n_sub, tried = coarsest_mesh(name)
        meshes = ts_meshes(name)
        results = {"cpet equal": [], "cpet default": [], "cpet default, sequential": [], "casadi": [],
                   "casadi time-scaled": []}
        for i in range(runs):
            results["cpet equal"].append(run_cpet(name, False))
            results["cpet default"].append(run_cpet(name, True))
            results["cpet default, sequential"].append(run_cpet(name, True, parallel=False))
            results["casadi"].append(run_casadi(name, n_sub))
            results["casadi time-scaled"].append(run_casadi_ts(name, meshes))
            for method, rs in results.items():
                r = rs[-1]
                print(f"{name:30s} run {i + 1} {method:13s} {r['seconds']:8.3f} s  J {r['objective']:.9g}  "
                      f"viol {r['max_violation']:.1e}  {r['status']}", flush=True)
        row = {"problem": name, "P": zoo.get(name).P, "casadi_mesh_search": tried,
               **{method: _median(rs) for method, rs in results.items()}}
        row["ratio_equal"] = row["cpet equal"]["seconds"] / row["casadi"]["seconds"]
        row["ratio_default"] = row["cpet default"]["seconds"] / row["casadi"]["seconds"]
        row["ratio_default_ts"] = row["cpet default"]["seconds"] / row["casadi time-scaled"]["seconds"]
        row["ratio_sequential_ts"] = row["cpet default, sequential"]["seconds"] / row["casadi time-scaled"]["seconds"]
        rows.append(row)
    return rows


def markdown(rows: list[dict]) -> str:
    head = ("| problem | P | CasADi n_sub | CasADi s | CasADi J | cpet equal s | J | ratio | "
            "CasADi TS s | CasADi TS J | cpet default s | J | ratio |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    lines = []
    for r in rows:
        c, e, d, ts = r["casadi"], r["cpet equal"], r["cpet default"], r["casadi time-scaled"]
        lines.append(f"| {r['problem']} | {r['P']} | {c['n_sub']} | {c['seconds']:.3f} | {c['objective']:.9g} | "
                     f"{e['seconds']:.3f} | {e['objective']:.9g} ({e['status']}) | {r['ratio_equal']:.2f} | "
                     f"{ts['seconds']:.3f} | {ts['objective']:.9g} | "
                     f"{d['seconds']:.3f} | {d['objective']:.9g} ({d['status']}) | {r['ratio_default_ts']:.2f} |")
    med_e = statistics.median(r["ratio_equal"] for r in rows)
    med_d = statistics.median(r["ratio_default_ts"] for r in rows)
    return head + "\n".join(lines) + (f"\n\nMedian time ratio cpet/CasADi: equal intervals {med_e:.2f}, "
                                      f"default against CasADi time-scaled {med_d:.2f}.\n")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("problems", nargs="*", default=list(zoo.ZOO))
    args = ap.parse_args(argv)
    doc = {"benchmark": "compare_zoo", "runs": args.runs, "pass_tol": PASS_TOL, "machine": machine_info()}
    doc["rows"] = compare(args.problems, args.runs)
    print(markdown(doc["rows"]))
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w") as fh:
            json.dump(doc, fh, indent=1, default=float)


if __name__ == "__main__":
    main()
