"""Write docs/performance.md from the benchmark JSON files (no number is typed by hand).

    python benchmarks/make_performance_doc.py [--results benchmarks/results] [--out docs/performance.md]

Reads compare.json, compare_zoo.json, gradient_cost.json, scaling.json, shooting.json, shooting_p100.json,
ipopt_path.json, maxmin_speed.json and, if present,
discrete_scaling.json (written by benchmarks/discrete_scaling.py).
"""

from __future__ import annotations

import argparse
import json
import os

HERE = os.path.dirname(os.path.abspath(__file__))


def _load(results: str, name: str):
    path = os.path.join(results, name)
    if not os.path.exists(path):
        return None
    with open(path) as fh:
        return json.load(fh)


def _machine(doc: dict) -> str:
    m = doc.get("machine", {})
    cpu = m.get("lscpu", {})
    load = ", ".join(f"{x:.1f}" for x in m.get("load_average", m.get("load_average_start", [])))
    return (f"{cpu.get('Model name', '?')}, {m.get('cpus', '?')} CPUs ({cpu.get('Hypervisor vendor', 'bare metal')}); "
            f"Python {m.get('python')}, numpy {m.get('numpy')}, scipy {m.get('scipy')}, casadi {m.get('casadi')}; "
            f"load average at start {load}")


def _machine_and_load(doc: dict) -> str:
    """ "Machine: …" with the load the run recorded in its settings."""
    load = doc["settings"].get("load")
    return "Machine: " + _machine(doc) + (f"; {load}" if load else "") + "."


def _compare(doc: dict) -> list[str]:
    out = ["## cpet against CasADi + IPOPT collocation", "",
           f"`python benchmarks/compare_casadi.py --json benchmarks/results/compare.json` — median of {doc['runs']} cold runs, "
           "alternating cpet / cpet (time scaling) / CasADi in one process. Machine: " + _machine(doc) + ".", "",
           "Times: build = structure compilation (cpet: tracing + SX graph + Jacobian; CasADi: NLP expressions + `nlpsol`), "
           "solve = the NLP solve (cpet: the strategy's outer loop including its own verify() checks). "
           "The violation column is cpet's `verify()` applied to each returned control (DOP853 rtol 1e-10, 10⁴ points per unit time); "
           "objective = the value each tool reports for its own control.", "",
           "| problem | method | p | build s | solve s | total s | objective | verify max viol. | NLP iter. |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in doc["rows"]:
        if "error" in r:
            out.append(f"| {r['problem']} | {r['method']} | {r['p']} | – | – | – | not run: {r['error']} | – | – |")
            continue
        label = r["method"] + (f" ({r['strategy']}, {r['nlp']})" if r["method"].startswith("cpet") else f" (Radau 3, {r['n_sub']} el./interval)")
        out.append(f"| {r['problem']} | {label} | {r['p']} | {r['build_seconds']:.3f} | {r['solve_seconds']:.3f} | {r['total_seconds']:.3f} | "
                   f"{r['objective']:.9g} | {r['max_violation']:.1e} | {r['nit']} |")
    out.append("")
    out += _verdict(doc["rows"])
    return out


def _compare_zoo(doc: dict) -> list[str]:
    """The zoo side by side: cpet (equal intervals, the default solve) against CasADi collocation of the
    same parameterization (equal intervals; time-scaled with the same three starts)."""
    rows = doc["rows"]
    out = ["## The zoo: cpet against CasADi + IPOPT collocation", "",
           f"`python benchmarks/compare_zoo.py --json benchmarks/results/compare_zoo.json` — median of {doc['runs']} cold run(s) "
           "per row, alternating in one process. Machine: " + _machine(doc) + ".", "",
           "CasADi: the zoo's independent statement (`benchmarks/zoo_reference.py`), Radau collocation of degree 3 of the same "
           f"piecewise-constant control on P equal intervals, IPOPT with the exact Hessian, on the coarsest mesh (n_sub elements "
           f"per interval) whose DOP853 re-simulation passes at {doc['pass_tol']:g}. cpet equal: `ControlGrid(p=P, time_scaling=False)`, "
           "the same parameterization. Seconds are wall seconds of the whole call (cpet: build + solve + verify(); CasADi: "
           "transcription + `nlpsol` + solve). J is the re-simulated objective; ratio = cpet s / CasADi s.", "",
           "| problem | P | CasADi n_sub | CasADi s | CasADi J | cpet equal s | J (status) | ratio |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        c, e = r["casadi"], r["cpet equal"]
        out.append(f"| {r['problem']} | {r['P']} | {c['n_sub']} | {c['seconds']:.3f} | {c['objective']:.9g} | {e['seconds']:.3f} | "
                   f"{e['objective']:.9g} ({e['status']}) | {r['ratio_equal']:.2f} |")
    ratios_e = sorted(r["ratio_equal"] for r in rows)
    ahead = sum(x <= 1.0 for x in ratios_e)
    out += ["", f"Equal intervals: median time ratio {_median(ratios_e):.2f}, cpet at or ahead of CasADi on {ahead} of {len(rows)}.", ""]
    return out + _compare_zoo_default(rows)


def _gap_to_casadi_ts(row: dict) -> float:
    """(cpet default J − CasADi time-scaled J) / |CasADi J|: negative where cpet's verified cost is lower."""
    casadi = row["casadi time-scaled"]["objective"]
    return (row["cpet default"]["objective"] - casadi) / max(abs(casadi), 1e-300)


def _compare_zoo_default(rows: list[dict]) -> list[str]:
    """The default solve against CasADi on the same time-scaled parameterization with the same three starts."""
    out = ["### The default solve against CasADi time-scaled", "",
           "cpet default: `ControlGrid(p=P)` (switching times free, the start pipeline: cold, equal, warm, polish). CasADi "
           "time-scaled: the same statement with the P interval durations as decisions (≥ 0, summing to T) and the same three "
           "ordered starts (time-scaled from the first guess, equal intervals, time-scaled warm from the equal-interval solution), "
           "each on its own coarsest passing mesh (n_sub cold/equal/warm); J is the lowest re-simulated cost among the passing "
           "starts and s the three solves' sum. ΔJ = (cpet J − CasADi J) / |CasADi J|: negative where cpet's verified cost is lower. "
           "cpet default runs its cold start in a second thread beside the equal and warm starts (`Starts.parallel`; cpu s: both "
           "threads); sequential s: the same solve with `Starts(parallel=False)`, every start on one core as CasADi's run, and "
           "ratio 1 core = sequential s / CasADi s.", "",
           "| problem | CasADi n_sub | CasADi s | CasADi J (start) | cpet default s | cpu s | J (status) | ΔJ | ratio | sequential s | ratio 1 core |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    sequential = all("cpet default, sequential" in r for r in rows)
    for r in rows:
        c, d = r["casadi time-scaled"], r["cpet default"]
        mesh = "/".join(str(c["n_sub"][k]) for k in ("cold", "equal", "warm"))
        gap = _gap_to_casadi_ts(r)
        seq = (f"{r['cpet default, sequential']['seconds']:.3f} | {r['ratio_sequential_ts']:.2f}" if sequential else "– | –")
        cpu = f"{d['cpu_seconds']:.3f}" if "cpu_seconds" in d else "–"
        out.append(f"| {r['problem']} | {mesh} | {c['seconds']:.3f} | {c['objective']:.9g} ({c['chosen']}) | {d['seconds']:.3f} | {cpu} | "
                   f"{d['objective']:.9g} ({d['status']}) | {gap:+.1e} | {r['ratio_default_ts']:.2f} | {seq} |")
    ratios = sorted(r["ratio_default_ts"] for r in rows)
    gaps = [_gap_to_casadi_ts(r) for r in rows]
    out += ["", f"Default solve against CasADi time-scaled: median time ratio {_median(ratios):.2f}, cpet at or ahead in time on "
            f"{sum(x <= 1.0 for x in ratios)} of {len(rows)}; cpet's cost lower by more than 1e-6 relative on "
            f"{sum(g < -1e-6 for g in gaps)}, within 1e-6 on {sum(abs(g) <= 1e-6 for g in gaps)}, higher by more on "
            f"{sum(g > 1e-6 for g in gaps)}."]
    if sequential:
        one = sorted(r["ratio_sequential_ts"] for r in rows)
        same = sum(r["cpet default, sequential"]["objective"] == r["cpet default"]["objective"] for r in rows)
        speed = sorted(r["cpet default"]["seconds"] / r["cpet default, sequential"]["seconds"] for r in rows)
        out += ["", f"On one core (sequential): median ratio {_median(one):.2f}, at or ahead on {sum(x <= 1.0 for x in one)} of "
                f"{len(rows)}. The parallel pipeline took {_median(speed):.2f} of the sequential wall time (median; "
                f"{speed[0]:.2f}–{speed[-1]:.2f}) and returned the same verified cost on {same} of {len(rows)}."]
    return out + [""]

def _median(xs: list) -> float:
    xs = sorted(xs)
    n = len(xs)
    return xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def _verdict(rows: list[dict]) -> list[str]:
    """Per problem: like-for-like totals and objectives, as ratios computed from the rows."""
    lines = ["Like for like (cpet without time scaling, each strategy, vs CasADi, same p):", ""]
    by = {}
    for r in rows:
        if "error" not in r:
            by.setdefault(r["problem"], {})[r["method"]] = r
    for prob, d in by.items():
        b = d.get("casadi")
        for method, a in d.items():
            if b is None or not (method == "cpet" or method.startswith("cpet [")):
                continue
            rel = (a["objective"] - b["objective"]) / abs(b["objective"])
            lines.append(f"- {prob}, {method} ({a['strategy']}): total time cpet/CasADi = {a['total_seconds'] / b['total_seconds']:.2f}; "
                         f"objective (cpet − CasADi)/|CasADi| = {rel:+.2e}; violations {a['max_violation']:.1e} / {b['max_violation']:.1e}.")
    return lines + [""]


def _gradient(doc: dict) -> list[str]:
    out = ["## One value-and-gradient call against one forward simulation", "",
           "`python benchmarks/gradient_cost.py --json benchmarks/results/gradient_cost.json` — minimum over batches. Machine: " + _machine(doc) + ".", "",
           "The Evaluator's calls go through CasADi's buffer interface; the last two columns time the plain Python call "
           "of the same compiled functions (arguments and results converted to and from DM).", "",
           "| problem | p | steps/interval | RK steps | n_z | functionals | build s | forward µs | forward µs/step | value+gradient µs | value+gradient µs/step | ratio | plain call: forward µs | plain call: value+gradient µs |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in doc["rows"]:
        cg = " (C)" if r.get("codegen") else ""
        plain = (f"{r['forward_plain_seconds'] * 1e6:.0f} | {r['gradient_plain_seconds'] * 1e6:.0f}"
                 if "forward_plain_seconds" in r else "– | –")
        out.append(f"| {r['problem']}{cg} | {r['p']} | {r['steps_per_interval']} | {r['rk_steps']} | {r['n_z']} | {r['n_functionals']} | {r['build_seconds']:.3f} | "
                   f"{r['forward_seconds'] * 1e6:.0f} | {r['forward_us_per_step']:.3f} | {r['gradient_seconds'] * 1e6:.0f} | {r['gradient_us_per_step']:.3f} | {r['ratio']:.2f} | {plain} |")
    return out + [""]


def _scaling(doc: dict) -> list[str]:
    cols = (("solve_ipopt", "IPOPT exact Hessian"), ("solve_ipopt_lm", "IPOPT limited-memory"),
            ("solve_ipopt_ms", "IPOPT exact Hessian, multiple shooting"), ("solve_slsqp", "SLSQP"))
    out = ["## Growth with p and with the number of states", "",
           "`python benchmarks/scaling.py --json benchmarks/results/scaling.json`. Machine: " + _machine(doc) + ".", ""]
    for axis, title, rows in (("p", "teo-free, 4 RK4 steps per interval, time scaling off", doc["by_p"]),
                              ("states", "random stable nonlinear systems, p = 20, 20 RK4 steps per interval", doc["by_states"])):
        shown = [(k, label) for k, label in cols if any(k in r for r in rows)]
        out += [f"### {title}", "",
                "| states | p | RK steps | n_z | build s | forward µs/step | value+gradient µs/step | ratio | "
                + " | ".join(f"{label} s / iter." for _, label in shown) + " |",
                "|---|---|---|---|---|---|---|---|" + "---|" * len(shown)]
        for r in rows:
            s = [f"{r[k]['seconds']:.2f} / {r[k]['nit']}" if r.get(k) else "–" for k, _ in shown]
            out.append(f"| {r['states']} | {r['p']} | {r['rk_steps']} | {r['n_z']} | {r['build_seconds']:.3f} | {r['forward_us_per_step']:.3f} | "
                       f"{r['gradient_us_per_step']:.3f} | {r['ratio']:.2f} | " + " | ".join(s) + " |")
        fits = doc.get("growth", {}).get(axis)
        if fits:
            names = {"build_seconds": "build", "gradient_seconds": "value+gradient call", **dict(cols)}
            out += ["", f"Fitted growth exponents k (seconds ≈ c·{'p' if axis == 'p' else 'n'}ᵏ, least squares in log–log): "
                    + "; ".join(f"{names[k]} {v:.2f}" for k, v in fits.items() if v is not None) + "."]
        out.append("")
    return out


SHOOTING = (("slsqp", "SLSQP"), ("slsqp-ms", "SLSQP, MS"), ("ipopt", "IPOPT"), ("ipopt-ms", "IPOPT, MS"))


def _shooting_cell(r: dict | None) -> str:
    if not r:
        return "–"
    if "cost" not in r:
        return f"{r['status']} ({r.get('seconds', float('nan')):.0f} s)" if "seconds" in r else r["status"]
    mark = "" if r["status"] == "SUCCESS" else f" {r['status']}"
    return f"{r['cost']:.7g}{mark}, {r['seconds']:.2f} s / {r['nit']}"


def _shooting_ratio(rows: dict) -> float | None:
    """IPOPT multiple / single shooting seconds where both end SUCCESS at the same cost (1e-6 relative)."""
    a, b = rows.get("ipopt-ms") or {}, rows.get("ipopt") or {}
    if a.get("status") == b.get("status") == "SUCCESS" and abs(a["cost"] - b["cost"]) <= 1e-6 * abs(b["cost"]) + 1e-12:
        return a["seconds"] / b["seconds"]
    return None


def _shooting(doc: dict, title: str = "Single and multiple shooting",
              command: str = "python benchmarks/shooting.py --json benchmarks/results/shooting.json") -> list[str]:
    present = {c for e in doc["problems"].values() for grids in e["rows"].values() for rows in grids.values() for c in rows}
    shown = [(k, label) for k, label in SHOOTING if k in present]
    out = [f"## {title}", "",
           f"`{command}`: each cell is one cold "
           "`solve(problem, ControlGrid(p=P, time_scaling=TS), strategy, nlp=..., formulation=..., starts='single')` "
           f"in its own subprocess, stopped after {doc['settings']['limit_seconds']:g} s (MS: multiple shooting); "
           "verified cost (status when not SUCCESS), seconds / NLP iterations. Last column: IPOPT multiple over "
           "single shooting seconds where both succeed at the same cost. " + _machine_and_load(doc), "",
           "| problem | P | strategy | grid | " + " | ".join(label for _, label in shown) + " | IPOPT MS / single |",
           "|---|---|---|---|" + "---|" * (len(shown) + 1)]
    ratios: dict = {}
    for name, entry in doc["problems"].items():
        for strategy, grids in entry["rows"].items():
            for grid, rows in grids.items():
                q = _shooting_ratio(rows)
                if q is not None:
                    ratios.setdefault((strategy, grid), []).append(q)
                cells = " | ".join(_shooting_cell(rows.get(k)) for k, _ in shown)
                out.append(f"| {name} | {entry['P']} | {strategy} | {grid} | {cells} | {'–' if q is None else f'{q:.2f}'} |")
    out += ["", "Median IPOPT multiple / single shooting seconds (rows where both succeed at the same cost): "
            + "; ".join(f"{s} on {g} intervals {sorted(v)[len(v) // 2]:.2f} over {len(v)} problems"
                        for (s, g), v in sorted(ratios.items())) + ".", ""]
    return out


def _shooting_p100(doc: dict) -> list[str]:
    return _shooting(doc, "Single and multiple shooting at p = 100",
                     "python benchmarks/shooting.py --only teo rayleigh crane --p 100 --configs slsqp ipopt ipopt-ms "
                     "--json benchmarks/results/shooting_p100.json")


IPOPT_PATH = (("slsqp", "SLSQP"), ("ipopt-exact", "IPOPT, exact Hessian"), ("ipopt-limited-memory", "IPOPT, limited-memory"))


def _ipopt_path(doc: dict) -> list[str]:
    """IPOPT against SLSQP with the default strategy: cells, time ratio and cost gap per problem."""
    out = ["## IPOPT against SLSQP, default strategy", "",
           "`python benchmarks/ipopt_path.py --json benchmarks/results/ipopt_path.json`: each cell is one cold "
           f"`{doc['settings']['call']}` in its own subprocess, stopped after {doc['settings']['limit_seconds']:g} s; "
           "verified cost (status when not SUCCESS), seconds / NLP iterations. Ratio: IPOPT (exact Hessian) over SLSQP "
           "seconds; gap: its cost's relative difference to SLSQP's. " + _machine_and_load(doc), "",
           "| problem | P | " + " | ".join(label for _, label in IPOPT_PATH) + " | ratio | gap |",
           "|---|---|" + "---|" * (len(IPOPT_PATH) + 2)]
    met = []
    for name, entry in doc["problems"].items():
        rows = entry["rows"]
        cmp = entry.get("against_slsqp", {}).get("ipopt-exact")
        cells = " | ".join(_shooting_cell(rows.get(k)) for k, _ in IPOPT_PATH)
        ratio, gap = ("–", "–") if cmp is None else (f"{cmp['time_ratio']:.2f}", f"{cmp['rel_gap_to_slsqp']:+.1e}")
        out.append(f"| {name} | {entry['P']} | {cells} | {ratio} | {gap} |")
        if cmp is not None:
            met.append(cmp["same_value_1e-6"] and cmp["within_1.5x_time"])
    out += ["", f"IPOPT with the exact Hessian at SLSQP's value (1e-6 relative) in at most 1.5× its time: {sum(met)} of "
            f"{len(doc['problems'])} problems.", ""]
    return out


def _maxmin_speed(doc: dict) -> list[str]:
    out = ["## Maxmin pipelines", "",
           f"`{doc['command']}`: each method of `solve_maxmin` with the example's "
           "own plan and grid, every structure compiled inside the timing. Machine: " + _machine(doc) + ".", "",
           "| example | method | δ | status | proven bracket | CPU s | wall s |", "|---|---|---|---|---|---|---|"]
    for r in doc["runs"]:
        lo, hi = r["bracket"] or (float("nan"), float("nan"))
        out.append(f"| {r['example']} | {r['method']} | {r['delta']:.10g} | {r['status']} | [{lo:.10g}, {hi:.10g}] | "
                   f"{r['cpu_seconds']:.1f} | {r['wall_seconds']:.1f} |")
    return out + [""]


def _sweep(doc: dict) -> list[str]:
    out = ["## Sweeps on Dask: 2 workers against 1", "",
           "`python benchmarks/sweep_throughput.py --json benchmarks/results/sweep_throughput.json` (and "
           "`--p 10 --steps 40 --json benchmarks/results/sweep_throughput_small.json` for small tasks): 16 lq points, "
           "every worker compiled beforehand, cluster start-up excluded.", "",
           "| task size | points | plain loop s | 1 worker s | 2 workers s | speedup 2 vs 1 | busy workers (Σ task s / wall) | Dask cost per task ms | load |",
           "|---|---|---|---|---|---|---|---|---|"]
    for d in doc:
        out.append(f"| p = {d['p']}, {d['steps_per_interval']} steps/interval, {d['per_task_solve_s'] * 1e3:.0f} ms/task | {d['points']} | "
                   f"{d['plain_loop_s']:.2f} | {d['dask_1_worker_s']:.2f} | {d['dask_2_workers_s']:.2f} | {d['speedup_2_vs_1']:.2f} | "
                   f"{d['concurrency_2_workers']:.2f} | {d['dask_overhead_per_task_s'] * 1e3:.1f} | {d['load_average']:.1f} |")
    return out + [""]


def _discrete(doc: dict) -> list[str]:
    out = ["## Discrete evaluator, growth in M", "", "From `benchmarks/discrete_scaling.py` (another engineer's benchmark), as written:", "", "```json",
           json.dumps({k: v for k, v in doc.items() if k != "machine"}, indent=1)[:6000], "```", ""]
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default=os.path.join(HERE, "results"))
    ap.add_argument("--out", default=os.path.join(HERE, "..", "docs", "performance.md"))
    args = ap.parse_args(argv)
    lines = ["# Performance", "",
             "Generated by `benchmarks/make_performance_doc.py` from the JSON the benchmarks wrote; "
             "rerun the commands below and this script to refresh it. Speed is measured here, never asserted in a unit test.", ""]
    for name, fn in (("compare.json", _compare), ("compare_zoo.json", _compare_zoo), ("gradient_cost.json", _gradient), ("scaling.json", _scaling),
                     ("shooting.json", _shooting), ("shooting_p100.json", _shooting_p100),
                     ("ipopt_path.json", _ipopt_path), ("maxmin_speed.json", _maxmin_speed),
                     ("discrete_scaling.json", _discrete)):
        doc = _load(args.results, name)
        if doc is not None:
            lines += fn(doc)
    sweeps = [d for d in (_load(args.results, n) for n in ("sweep_throughput.json", "sweep_throughput_small.json")) if d]
    if sweeps:
        lines += _sweep(sweeps)
    notes = _load(args.results, "notes.json")
    if notes:
        lines += ["## Notes", ""] + [f"- {n}" for n in notes.get("notes", [])] + [""]
    with open(args.out, "w") as fh:
        fh.write("\n".join(lines))


if __name__ == "__main__":
    main()
