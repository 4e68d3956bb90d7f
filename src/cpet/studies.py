"""Engineering studies built on ``sweep``: an extreme of a state over a grid, and robustness of tuned values.

* ``extreme_state_study``: solve an example at every point of a grid and tabulate the
  minimum (or maximum) of one state along each optimal trajectory, e.g. the abort
  landing's minimum altitude over windshear intensity k × initial altitude h0
  (``abort_landing``).
* ``robustness_study``: fix the decision values of one solution (tuned PID gains) and
  verify() them at every point of a grid, e.g. the ship autopilot over disturbances d
  (``ship_pid``): the worst-case constraint violation and where it happens.

Both go through the example registry and the factory keywords, so they run for any
registered example; every point is a Dask task with its own file (resumable).  The
table is written to ``out/study.csv`` and ``out/study.json``.  ``python -m cpet.studies``
runs them as commands (see docs/studies.md).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ProblemError
from .solution import Solution
from .sweep import SweepResult, _csv, _resolve, _jsonable, _parse_value, _write_atomic, connect, sweep

__all__ = ["Study", "extreme_state_study", "robustness_study", "abort_landing", "ship_pid", "main"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Study:
    """A study's table (one row per grid point, grid order) and the sweep behind it."""

    rows: tuple
    sweep: SweepResult
    column: str                # the studied quantity: "min_h", "max_violation", ...

    @property
    def worst(self) -> dict | None:
        """The row with the worst value of ``column``: the lowest minimum, the largest violation."""
        vals = [(r[self.column], r) for r in self.rows if isinstance(r.get(self.column), (int, float))
                and math.isfinite(r[self.column])]
        if not vals:
            return None
        pick = max if self.column == "max_violation" or self.column.startswith("max_") else min
        return pick(vals, key=lambda vr: vr[0])[1]


def _write(out: Path, study: Study) -> Study:
    rows = [_jsonable(r) for r in study.rows]
    _write_atomic(out / "study.json", json.dumps({"column": study.column, "worst": _jsonable(study.worst),
                                                   "rows": rows}, indent=1))
    table = [{"params": r["params"], **{k: v for k, v in r.items() if k != "params"}} for r in rows]
    _write_atomic(out / "study.csv", _csv(table))
    return study


def extreme_state_study(example, grid, *, state: str, out, sense: str = "min", **sweep_kwargs) -> Study:
    """Solve ``example`` at every grid point; tabulate the min (or max) of ``state`` along each trajectory.

    Parameters
    ----------
    example : example name (or Example or factory callable), see ``sweep``.
    grid : parameter grid, see ``points_from``.
    state : state name, e.g. "h" for an altitude.
    out : study directory.
    sense : "min" or "max".
    sweep_kwargs : passed to ``sweep`` (solve_kwargs, client, address, workers, progress, ...).

    Returns
    -------
    Study whose rows hold the point's parameters, ``state``, ``status``, ``value`` (the example's
    reported value) and ``{sense}_{state}`` with the time ``t_{sense}`` where it occurs.
    """
    if sense not in ("min", "max"):
        raise ProblemError(f"sense: got {sense!r}; use 'min' or 'max'.")
    out = Path(out)
    res = sweep(example, grid, out=out, **sweep_kwargs)
    col = f"{sense}_{state}"
    rows = []
    for r in res.rows:
        row = {"params": r["params"], "state": r["state"], "status": r["status"], "value": r["value"],
               col: None, f"t_{sense}": None, "error": r["error"]}
        if r["file"] and r["status"] not in (None, "ERROR"):
            sol = Solution.load(out / r["file"])
            states = list(sol.names.get("states", []))
            if state not in states:
                raise ProblemError(f"state: {state!r} is not a state of {sol.problem_name}; its states are {states}.")
            x = sol.x[states.index(state)]
            k = int(np.argmin(x) if sense == "min" else np.argmax(x))
            row[col], row[f"t_{sense}"] = float(x[k]), float(sol.t[k])
        rows.append(row)
    return _write(out, Study(rows=tuple(rows), sweep=res, column=col))


def robustness_study(example, grid, *, tuned, out, tol: float = 1e-6, **sweep_kwargs) -> Study:
    """Verify the fixed decision values of ``tuned`` at every grid point (no re-solve).

    Parameters
    ----------
    example : example name (or Example or factory callable) whose factory takes the grid's keywords.
    grid : parameter grid, e.g. ``{"d": [-0.6, -0.3, 0.0, 0.3, 0.6]}``.
    tuned : Solution or path to a saved Solution (same problem structure at every point).
    out : study directory.
    tol : a point is feasible when its largest violation is at most ``tol``.

    Returns
    -------
    Study with ``max_violation``, the worst constraint and its time, and the recomputed cost per
    point; ``Study.worst`` is the worst case.
    """
    out = Path(out)
    res = sweep(example, grid, out=out, check=tuned, solve_kwargs={"tol": tol}, **sweep_kwargs)
    rows = tuple({"params": r["params"], "state": r["state"], "status": r["status"],
                  "max_violation": r["max_violation"], "worst": r.get("worst"), "worst_t": r.get("worst_t"),
                  "cost": r["cost"], "error": r["error"]} for r in res.rows)
    return _write(out, Study(rows=rows, sweep=res, column="max_violation"))


def abort_landing(k, h0, *, out, example: str = "abort-landing", state: str = "h", **sweep_kwargs) -> Study:
    """Abort landing in a downburst: minimum altitude over windshear intensity k × initial altitude h0."""
    return extreme_state_study(example, {"k": list(k), "h0": list(h0)}, state=state, out=out, **sweep_kwargs)


def ship_pid(d, *, out, example: str = "ship-pid", tuned=None, client=None, address=None, workers=None,
             **sweep_kwargs) -> Study:
    """Ship autopilot: worst-case constraint violation of the tuned PID gains over disturbances d.

    Without ``tuned`` the example is first solved at its defaults (a one-point sweep in
    ``out/tuned``, resumable like any sweep) and its gains are the ones checked in
    ``out/robustness``.
    """
    _resolve(example)  # an unknown example is an error before any cluster starts
    out = Path(out)
    with connect(client, address, workers) as c:
        if tuned is None:
            res = sweep(example, [{}], out=out / "tuned", client=c, **sweep_kwargs)
            row = res.rows[0]
            if row["status"] in (None, "ERROR"):
                raise ProblemError(f"tuned: solving {example!r} at its defaults failed ({row['error']}); "
                                   "fix that first or pass tuned=PATH.")
            if row["state"] != "done":
                log.warning("the tuned solve of %s did not succeed (%s); checking its gains anyway", example, row["error"])
            tuned = out / "tuned" / row["file"]
        return robustness_study(example, {"d": list(d)}, tuned=tuned, out=out / "robustness", client=c,
                                **sweep_kwargs)


# -- the commands (python -m cpet.studies ...) -------------------------------------------------
def _values(text: str) -> list:
    """Split ``1,2,[0,1]`` on the commas outside brackets; each piece is parsed as JSON if it can be."""
    pieces, depth, cur = [], 0, ""
    for ch in text:
        depth += (ch == "[") - (ch == "]")
        if ch == "," and depth == 0:
            pieces.append(cur)
            cur = ""
        else:
            cur += ch
    return [_parse_value(v.strip()) for v in pieces + [cur] if v.strip()]


def _params(items) -> dict:
    out = {}
    for item in items or []:
        name, sep, values = item.partition("=")
        if not sep or not name or not values:
            raise ProblemError(f"--param: got {item!r}; write NAME=V1,V2,... e.g. --param T=1,2,3.")
        out[name] = _values(values)
    return out


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m cpet.studies", description="cpet studies on Dask.")
    sub = ap.add_subparsers(dest="study", required=True)
    cmds = {
        "abort-landing": "minimum altitude over windshear intensity k x initial altitude h0",
        "ship-pid": "worst-case constraint violation of the tuned PID gains over disturbances d",
        "extreme": "min or max of a state along the optimal trajectory over a parameter grid",
        "robustness": "verify one solution's decision values over a parameter grid",
    }
    for name, help_ in cmds.items():
        p = sub.add_parser(name, help=help_, description=help_)
        if name in ("extreme", "robustness"):
            p.add_argument("example")
            p.add_argument("--param", action="append", metavar="NAME=V1,V2", help="grid values (repeat)")
        else:
            p.add_argument("--example", default=name)
        if name == "abort-landing":
            p.add_argument("--k", required=True, type=_values, help="windshear intensities, e.g. 0.6,0.8,1.0,1.2")
            p.add_argument("--h0", required=True, type=_values, help="initial altitudes, e.g. 600,800")
        if name == "ship-pid":
            p.add_argument("--d", required=True, type=_values, help="disturbances, e.g. --d=-0.6,-0.3,0,0.3,0.6")
        if name in ("abort-landing", "extreme"):
            p.add_argument("--state", default="h" if name == "abort-landing" else None, required=name == "extreme")
        if name == "extreme":
            p.add_argument("--sense", default="min", choices=("min", "max"))
        if name in ("ship-pid", "robustness"):
            p.add_argument("--tuned", required=name == "robustness", help="saved Solution whose values are checked")
        p.add_argument("--out", required=True)
        where = p.add_mutually_exclusive_group()
        where.add_argument("--workers", type=int)
        where.add_argument("--address")
    return ap


def _run(args) -> Study:
    kw = {"out": args.out, "workers": args.workers, "address": args.address, "progress": sys.stdout.isatty()}
    if args.study == "abort-landing":
        return abort_landing(args.k, args.h0, example=args.example, state=args.state, **kw)
    if args.study == "ship-pid":
        return ship_pid(args.d, example=args.example, tuned=args.tuned, **kw)
    if args.study == "extreme":
        return extreme_state_study(args.example, _params(args.param), state=args.state, sense=args.sense, **kw)
    return robustness_study(args.example, _params(args.param), tuned=args.tuned, **kw)


def main(argv=None) -> int:
    """Run a study command; print its table.  Exit code 0 all points done, 1 some failed, 2 bad input."""
    from rich.console import Console
    from rich.table import Table

    args = _parser().parse_args(argv)
    err = Console(stderr=True)
    try:
        study = _run(args)
    except (ProblemError, ValueError, OSError) as exc:
        err.print(f"cpet studies: {exc}", markup=False, highlight=False)
        return 2
    except KeyboardInterrupt:
        err.print(f"cpet studies: interrupted; run the same command to resume ({args.out}).", markup=False)
        return 130
    table = Table(title=f"{args.study}: {study.column}")
    keys = [k for k in study.rows[0] if k not in ("params", "error")] if study.rows else []
    names = list(study.rows[0]["params"]) if study.rows else []
    for k in names + keys:
        table.add_column(k)
    for r in study.rows:
        table.add_row(*[_cell(r["params"].get(k)) for k in names], *[_cell(r.get(k)) for k in keys])
    Console().print(table)
    for r in study.sweep.failed:
        err.print(f"  failed {r['name']}: {r['error']}", markup=False, highlight=False)
    return study.sweep.exit_code


def _cell(v) -> str:
    from rich.markup import escape

    return f"{v:.6g}" if isinstance(v, float) else "" if v is None else escape(str(v))


if __name__ == "__main__":
    sys.exit(main())
