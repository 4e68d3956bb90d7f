"""The problem zoo: plain ``solve(problem, ControlGrid(p=P))`` on every zoo problem, nothing tuned.

For each problem of ``cpet.zoo``: the default solve (time scaling on, the start pipeline) and
the equal-interval solve (``time_scaling=False``), against the published continuous optimum
and the independent equal-interval value of the same piecewise-constant control (CasADi +
IPOPT collocation, re-simulated: ``benchmarks/zoo_reference.py``).  Writes a JSON file and the
page docs/zoo.md.

    cpet zoo                                    # every problem, P of the zoo
    cpet zoo --p 50                             # the p-study point P = 50
    cpet zoo --only bryson-denham goddard --json out/zoo.json --markdown docs/zoo.md
    cpet zoo --only hypersensitive --update     # that row of benchmarks/results/zoo.json again, the rest kept
    cpet zoo --from-json benchmarks/results/zoo.json --p-study benchmarks/results/zoo_p50.json \
        --markdown docs/zoo.md                  # the page, with the P = 50 section
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import platform
import time
from datetime import datetime, timezone
from pathlib import Path

from ..grid import ControlGrid
from ..solve import solve
from ..zoo import ZOO
from .pages import replaced_rows

__all__ = ["run_problem", "updated", "markdown", "parser", "run"]

log = logging.getLogger(__name__)
REFERENCE = Path("benchmarks") / "results" / "zoo_reference.json"


def run_problem(name: str, p: int | None = None, figures: str | None = None) -> dict:
    """The default and the equal-interval solve of one zoo problem, with its references; with
    ``figures`` (a directory) the default solve's figures go to ``<figures>/<name>/``."""
    entry = ZOO[name]
    p = entry.P if p is None else int(p)
    row = {"name": name, "P": p, "published": entry.published, "features": list(entry.features)}
    for key, scaled in (("default", True), ("equal", False)):
        start = time.perf_counter()
        sol = solve(entry.problem(), ControlGrid(p=p, time_scaling=scaled))
        row[key] = {"status": sol.status.name, "cost": sol.cost, "max_violation": sol.max_violation,
                    "terminal_error": sol.terminal_error, "T": sol.T, "nit": sol.nit,
                    "seconds": time.perf_counter() - start, "message": sol.message,
                    "starts": [{"label": s.label, "status": s.status, "cost": s.cost} for s in sol.starts]}
        log.info("%s p=%d %s: %s %.10g", name, p, key, sol.status.name, sol.cost)
        if figures and scaled:
            from ..plot import figures as make_figures
            from ..plot import save_figures

            save_figures(make_figures(sol), Path(figures) / name)
    return row


def updated(earlier: dict, rows: list[dict], p: int | None, measured: str) -> dict:
    """The stored run ``earlier`` (the JSON of ``cpet zoo``) with ``rows`` in place of its rows of the
    same problems (new problems appended), each marked with the date it was ``measured``; the
    run's other rows and its settings are kept.  The runs must share ``p`` (the zoo's own P: None)."""
    _same_p(earlier, p)
    fresh = [dict(r, measured=measured) for r in rows]
    return {**earlier, "rows": replaced_rows(earlier["rows"], fresh, lambda r: r["name"])}


def _same_p(earlier: dict, p: int | None) -> None:
    from ..errors import OptionsError

    if earlier.get("p") != p:
        raise OptionsError(f"--update: the stored run was made with --p {earlier.get('p')}, this one with --p {p}; "
                           "give the same --p, or run every problem without --update.")


def _dated(rows: list[dict], stamp: str) -> str:
    """The sentence naming the rows measured on another date than the page (``updated``), or ""."""
    other = [f"{r['name']} ({r['measured']})" for r in rows if r.get("measured", stamp) != stamp]
    return f"  Measured on another date: {', '.join(other)}." if other else ""


def _reference(p_of: dict) -> dict:
    """{name: equal-interval reference value at that problem's P} from the reference JSON, if present."""
    if not REFERENCE.exists():
        return {}
    problems = json.loads(REFERENCE.read_text())["problems"]
    out = {}
    for name, rec in problems.items():
        p = p_of.get(name)
        if p is None:
            continue
        if rec.get("P") == p:
            out[name] = rec["resimulated_cost"]
        elif (rec.get("at_P50") or {}).get("P") == p:
            out[name] = rec["at_P50"]["resimulated_cost"]
    return out


def _g(v, fmt=".8g") -> str:
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def _gap(value, ref) -> str:
    if value is None or ref is None or not math.isfinite(value) or ref == 0:
        return "—"
    return f"{100 * (value - ref) / abs(ref):+.3f} %"


def markdown(rows: list[dict], note: str = "", run: dict | None = None, command: str = "cpet zoo",
             p_study: dict | None = None) -> str:
    """The page: one row per problem, its columns, and how they were made (``run``: when and where);
    ``p_study`` (the JSON of a ``cpet zoo --p 50`` run) adds the section against the published optimum."""
    from .pages import generated_line

    ref = _reference({r["name"]: r["P"] for r in rows})
    run = run or {}
    stamp = run.get("measured") or datetime.now(timezone.utc).strftime("%Y-%m-%d")
    where = f"Python {run.get('python', platform.python_version())}, {run.get('machine', platform.machine())}"
    lines = [
        "# The problem zoo",
        "",
        "What this page measures: how close a plain `solve()`, with nothing tuned, comes to the published "
        "optimum of classic optimal control problems, on equal intervals and with time scaling.",
        "",
        generated_line(command),
        "",
        f"Measured {stamp} by `cpet zoo` ({where}); do not edit "
        "by hand.  Each problem is a plain `Problem` (`cpet.zoo`, its source cited there) solved by "
        "`solve(problem, ControlGrid(p=P))` with nothing tuned: the default start pipeline, SLSQP, verify() "
        "on 10⁴ points per unit of scaled time." + (f"  {run['note']}" if run.get("note") else "") + _dated(rows, stamp),
        "",
        "- **published**: the continuous optimum of the source;",
        "- **reference, equal**: an independent value of the same piecewise-constant control on P equal "
        "intervals (CasADi + IPOPT Radau collocation, mesh refined, re-simulated by DOP853; "
        "`benchmarks/zoo_reference.py`); cpet's equal-interval value should match it;",
        "- **cpet, equal**: `ControlGrid(p=P, time_scaling=False)`;",
        "- **cpet, default**: `ControlGrid(p=P)` (time scaling: switching times are decisions, so it may go "
        "below the equal-interval reference, never below the published optimum by more than round-off);",
        "- **gap**: default against published.",
        "",
        "| problem | P | published | reference, equal | cpet, equal | cpet, default | gap | status | violation | terminal | s |",
        "|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|",
    ]
    for r in rows:
        d, e = r["default"], r["equal"]
        lines.append(f"| {r['name']} | {r['P']} | {_g(r['published'])} | {_g(ref.get(r['name']))} | {_g(e['cost'])} "
                     f"({e['status']}) | {_g(d['cost'])} | {_gap(d['cost'], r['published'])} | {d['status']} | "
                     f"{_g(d['max_violation'], '.1e')} | {_g(d['terminal_error'], '.1e')} | {d['seconds']:.1f} |")
    for r in rows:
        if r["default"]["status"] != "SUCCESS":
            why = ZOO[r["name"]].shortfall if r["name"] in ZOO else ""
            lines += ["", f"**{r['name']}** ({r['default']['status']}): {why or 'no reason is recorded.'}"]
    if p_study:
        lines += ["", *p_study_section(p_study)]
    lines += ["", *FIGURES_SECTION]
    if note.strip():
        lines += ["", note.strip()]
    return "\n".join(lines) + "\n"


#: The figures of one zoo problem, made by ``cpet zoo --only van-der-pol-state --figures docs/images/zoo``.
FIGURES_SECTION = [
    "## One problem drawn: van-der-pol-state",
    "",
    "The default solve of van-der-pol-state (P = 20): the state limit y2 ≥ −0.4 drawn on the state "
    "it bounds, the switching times the time scaling chose, and the constraint g(t) ≤ 0 between the grid "
    "points.  Made by "
    "`cpet zoo --only van-der-pol-state --figures docs/images/zoo --json /tmp/zoo.json`.",
    "",
    "![States of van-der-pol-state](images/zoo/van-der-pol-state/states.png)",
    "![Controls of van-der-pol-state](images/zoo/van-der-pol-state/controls.png)",
    "![Constraint of van-der-pol-state](images/zoo/van-der-pol-state/constraints.png)",
]

#: Tolerance of the p-study against the published continuous optimum (relative).
PUBLISHED_TOL = 0.01


def p_study_section(data: dict) -> list[str]:
    """Markdown lines: each problem at the p-study's P against its published continuous optimum,
    and for every problem outside ``PUBLISHED_TOL`` the reason its ZooProblem states."""
    rows = data["rows"]
    p = {r["P"] for r in rows}
    label = f"P = {p.pop()}" if len(p) == 1 else "the p-study"
    ref = _reference({r["name"]: r["P"] for r in rows})
    lines = [
        f"## At {label}: against the published optimum",
        "",
        f"Measured {data.get('measured', '?')} by `cpet zoo --p {rows[0]['P']}`.  A piecewise-constant control "
        f"approaches a continuous optimum as P grows; at {label} the default solve should be within "
        f"{100 * PUBLISHED_TOL:g} % of the published value." + (f"  {data['note']}" if data.get("note") else "")
        + _dated(rows, data.get("measured", "?")),
        "",
        "| problem | P | published | reference, equal | cpet, equal | cpet, default | gap | within 1 % | status | s |",
        "|---|---:|---:|---:|---:|---:|---:|:---:|---|---:|",
    ]
    outside = []
    for r in rows:
        d, e = r["default"], r["equal"]
        gap = _relative(d["cost"], r["published"])
        ok = gap is not None and gap <= PUBLISHED_TOL
        if not ok:
            outside.append(r["name"])
        lines.append(f"| {r['name']} | {r['P']} | {_g(r['published'])} | {_g(ref.get(r['name']))} | {_g(e['cost'])} "
                     f"({e['status']}) | {_g(d['cost'])} | {_gap(d['cost'], r['published'])} | "
                     f"{'yes' if ok else 'no'} | {d['status']} | {d['seconds']:.1f} |")
    for name in outside:
        why = ZOO[name].shortfall if name in ZOO else ""
        lines += ["", f"**{name}**: {why or 'outside the tolerance; no reason is recorded.'}"]
    return lines


def _relative(value, published) -> float | None:
    try:
        value, published = float(value), float(published)
    except (TypeError, ValueError):
        return None
    if not (math.isfinite(value) and math.isfinite(published)):
        return None
    return abs(value - published) / max(abs(published), 1e-12)


def parser(ap: argparse.ArgumentParser) -> argparse.ArgumentParser:
    ap.add_argument("--only", nargs="+", default=None, metavar="NAME", help="these zoo problems (default: all)")
    ap.add_argument("--p", type=int, default=None, help="intervals for every problem (default: each problem's P)")
    ap.add_argument("--json", default="benchmarks/results/zoo.json", help="where the rows are written")
    ap.add_argument("--markdown", default=None, help="write the page here (e.g. docs/zoo.md)")
    ap.add_argument("--from-json", default=None, help="rebuild the page from an earlier JSON, no solves")
    ap.add_argument("--update", action="store_true",
                    help="replace only the solved problems' rows in the JSON at --json, keep the others")
    ap.add_argument("--figures", default=None, metavar="DIR",
                    help="save the default solve's figures of each problem under DIR/<problem>/")
    ap.add_argument("--p-study", default=None, metavar="JSON",
                    help="the JSON of a `cpet zoo --p 50` run: adds the section against the published optimum")
    return ap


def run(args) -> str:
    """Solve the zoo (or read an earlier run) and write the JSON and the page; return the page."""
    from ..errors import OptionsError

    if args.from_json:
        data = json.loads(Path(args.from_json).read_text())
        rows, run_info = data["rows"], {k: data[k] for k in ("measured", "python", "machine", "note") if k in data}
    else:
        names = args.only or list(ZOO)
        unknown = sorted(set(names) - set(ZOO))
        if unknown:
            raise OptionsError(f"--only: no zoo problem called {unknown}; known: {', '.join(ZOO)}.")
        stored = Path(args.json)
        if args.update and not stored.exists():
            raise OptionsError(f"--update: no stored run at {stored}; give its path with --json, or run without --update.")
        earlier = json.loads(stored.read_text()) if args.update else None
        if earlier is not None:
            _same_p(earlier, args.p)                 # before any solve
        rows = [run_problem(n, args.p, args.figures) for n in names]
        run_info = {"measured": datetime.now(timezone.utc).strftime("%Y-%m-%d"),
                    "python": platform.python_version(), "machine": platform.machine()}
        data = {"p": args.p, **run_info, "rows": rows}
        if args.update:
            data = updated(earlier, rows, args.p, run_info["measured"])
            rows, run_info = data["rows"], {k: data[k] for k in ("measured", "python", "machine", "note") if k in data}
        stored.parent.mkdir(parents=True, exist_ok=True)
        stored.write_text(json.dumps(data, indent=1, default=float))
    command = f"cpet zoo --from-json {args.from_json}" if args.from_json else "cpet zoo"
    p_study = None
    if args.p_study:
        p_study = json.loads(Path(args.p_study).read_text())
        command += f" --p-study {args.p_study}"
    text = markdown(rows, run=run_info, command=command + (f" --markdown {args.markdown}" if args.markdown else ""),
                    p_study=p_study)
    if args.markdown:
        Path(args.markdown).parent.mkdir(parents=True, exist_ok=True)
        Path(args.markdown).write_text(text)
    return text
