"""The thesis' three constraint strategies against pointwise enforcement, measured side by side.

teo, crane, rayleigh × {equal intervals, time-scaled} × {transcription, penalty, exact penalty,
pointwise}: value, status, verify()'s violation, outer steps, NLP iterations, gradient calls and
time of one cold start each (the example's thesis p, its NLP backend and guess).  Writes the JSON
and the section ``four-strategies`` of docs/strategies.md.

    cpet study four-strategies --json benchmarks/results/four_strategies.json --markdown docs/strategies.md

``--update`` reruns only the given ``--examples`` × ``--grids`` × ``--strategies`` and replaces
those rows of the existing JSON (so a long study can run in parts).  A run stopped by a time limit
on its invocation (``timeout 900 cpet study ...``) leaves no row; the JSON's ``unfinished`` list
records it (example, grid, strategy, the limit in seconds) and the table shows it as not finished.
"""

from __future__ import annotations

import argparse
import json
import logging
import platform
import time
from dataclasses import replace
from pathlib import Path

from ..examples import get
from .pages import generated_line, replaced_rows, today, write_section

log = logging.getLogger(__name__)

EXAMPLES = ["teo", "crane", "rayleigh"]
GRIDS = {"equal": False, "time-scaled": True}
STRATEGIES = ["transcription", "penalty", "exact-penalty", "pointwise"]
KEY = "four-strategies"
COMMAND = ("cpet study four-strategies --from-json benchmarks/results/four_strategies.json "
           "--markdown docs/strategies.md")


def run_one(name: str, grid: str, strategy: str) -> dict:
    """One cold start of ``name`` on its thesis p with ``strategy``; time scaling per ``grid``."""
    from ..solve import solve

    ex = get(name)
    options = ex.options
    g = replace(ex.grid_for(None, options), time_scaling=GRIDS[grid])
    start, cpu = time.perf_counter(), time.process_time()
    sol = solve(ex.problem(**options), g, strategy, ex.nlp, guess=ex.guess, starts="single")
    return {"example": name, "grid": grid, "strategy": strategy, "p": g.p, "nlp": sol.nlp, "value": sol.cost,
            "reference_value": ex.reference_value, "status": sol.status.name, "max_violation": sol.max_violation,
            "outer_steps": len(sol.outer), "nlp_iterations": sol.nit, "gradient_calls": sol.njev,
            "seconds": time.perf_counter() - start, "cpu_seconds": time.process_time() - cpu,
            "measured": today()}


def _row(r: dict) -> str:
    gap = 100 * (r["value"] - r["reference_value"]) / abs(r["reference_value"])
    return (f"| {r['example']} | {r['grid']} | {r['strategy']} | {r['value']:.7g} | {gap:+.3f} % | {r['status']} | "
            f"{r['max_violation']:.1e} | {r['outer_steps']} | {r['nlp_iterations']} | {r['gradient_calls']} | "
            f"{r['seconds']:.1f} | {r['cpu_seconds']:.1f} |")


def _unfinished(u: dict) -> str:
    """A run stopped by the time limit of the study's invocation (``unfinished`` in the JSON)."""
    return (f"| {u['example']} | {u['grid']} | {u['strategy']} | — | — | not finished in {u['seconds']:.0f} s "
            f"(wall, the limit) | — | — | — | — | > {u['seconds']:.0f} | — |")


def markdown(data: dict) -> str:
    """The section: what was measured, how, and one row per example, grid and strategy."""
    runs = [(r, _row) for r in data["rows"]] + [(u, _unfinished) for u in data.get("unfinished", [])]
    runs.sort(key=lambda run: (EXAMPLES.index(run[0]["example"]) if run[0]["example"] in EXAMPLES else 99,
                               list(GRIDS).index(run[0]["grid"]), STRATEGIES.index(run[0]["strategy"])))
    dates = sorted({r["measured"] for r, _ in runs})
    lines = [
        "## Pointwise enforcement next to the thesis' strategies",
        "",
        "`Pointwise` (`strategy=\"pointwise\"`, not in the thesis) imposes g + η ≤ 0 at every RK stage point and "
        "at T, as a direct-collocation user would, and raises η where verify() finds a violation between the "
        "points (`cpet.strategies.pointwise`).  It has no smoothing or penalty parameter: an outer step is one NLP "
        "solve, but the NLP has one inequality per stage point (p·steps·stages + 1 per constraint: 1601 on "
        "400 RK4 steps) where the thesis' strategies have one integral each.",
        "",
        f"Measured {', '.join(dates)} (Python {data['python']}, {data['machine']}, on a machine shared with other "
        "jobs: the times are under load) in one run of this study.  Each row is one cold start "
        "(`starts=\"single\"`) on the example's thesis p with its NLP backend; *equal* is `time_scaling=False`, "
        "*time-scaled* the default grid; verify() on 10⁴ points per unit s.  The gap is to the equal-interval "
        "optimum of the example (docs/reproduction.md); a time-scaled value may lie below it.",
        "",
        "| example | grid | strategy | value | gap | status | max violation | outer | NLP it. | gradients | "
        "s (wall) | s (CPU) |",
        "|---|---|---|---:|---:|---|---:|---:|---:|---:|---:|---:|",
        *[show(r) for r, show in runs],
        "",
        generated_line(COMMAND),
    ]
    return "\n".join(lines) + "\n"


def parser(ap: argparse.ArgumentParser) -> argparse.ArgumentParser:
    ap.add_argument("--json", default="benchmarks/results/four_strategies.json")
    ap.add_argument("--markdown", default="docs/strategies.md", help="the page whose section is (re)written")
    ap.add_argument("--examples", default=",".join(EXAMPLES))
    ap.add_argument("--grids", default=",".join(GRIDS), help="equal, time-scaled")
    ap.add_argument("--strategies", default=",".join(STRATEGIES))
    ap.add_argument("--from-json", default=None, help="rewrite the section from a JSON file of an earlier run (no solves)")
    ap.add_argument("--update", action="store_true",
                    help="rerun only --examples × --grids × --strategies and replace those rows of the existing --json")
    return ap


def run(args) -> str:
    """Solve (or read an earlier run), write the JSON and the section; return the section."""
    if args.from_json:
        data = json.loads(Path(args.from_json).read_text())
    else:
        rows = []
        for name in args.examples.split(","):
            for grid in args.grids.split(","):
                for strategy in args.strategies.split(","):
                    rows.append(run_one(name, grid, strategy))
                    log.info("%s", json.dumps(rows[-1]))
        key = lambda r: (r["example"], r["grid"], r["strategy"])  # noqa: E731
        stored = json.loads(Path(args.json).read_text()) if args.update and Path(args.json).exists() else {}
        rows = replaced_rows(stored.get("rows", []), rows, key)
        done = {key(r) for r in rows}
        unfinished = [u for u in stored.get("unfinished", []) if key(u) not in done]
        data = {"python": platform.python_version(), "machine": platform.machine(), "rows": rows,
                **({"unfinished": unfinished} if unfinished else {})}
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(data, indent=1))
    text = markdown(data)
    write_section(Path(args.markdown), KEY, text, "cpet study four-strategies")
    return text
