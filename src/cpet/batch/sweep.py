"""Batch solving on Dask: every point of a parameter grid is one task, nothing lost.

``sweep(factory, grid, out=DIR)`` builds one Problem per point of a parameter
grid (``factory(**point)``), solves it on a Dask cluster, and writes each
finished point's Solution at once, atomically, to ``DIR/points/NAME.json``
(NAME is made from the point's parameters plus a short hash, so it is a safe
file name and unique; the Solution's ``point`` field holds the parameters).
At the end ``DIR/summary.csv`` and ``DIR/summary.json`` list every point with
its state:

* ``done``    a valid Solution file whose solve succeeded;
* ``failed``  the solve did not succeed (its status is the error), or the task
  raised (the error and traceback are in ``DIR/points/NAME.error.json``), or
  the task was lost with its worker more often than Dask's retries allow;
* ``pending`` not run yet (the sweep was interrupted).

Running the same sweep again skips every point whose file loads as a valid
Solution of that point (resume); damaged files are set aside and re-run.
``DIR/sweep.json`` records what was swept (factory and solve settings) so a
different sweep is not mixed into the same directory by mistake.

Files are written by the client (the process that called ``sweep``), so a
remote cluster (``address=``) needs no shared file system.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import OptionsError
from ..grid import ControlGrid
from ..solution import Solution
from .cluster import connect, run_tasks
from .points import canonical, jsonable, point_name, points_from
from .store import FORMAT, ROW_FIELDS, VERSION, csv_text, resumed, store, write_atomic
from .tasks import CheckTask, SolveTask, example_of

__all__ = ["sweep", "SweepResult", "SOLVE_KEYS"]

log = logging.getLogger(__name__)

SOLVE_KEYS = ("grid", "strategy", "nlp", "guess", "tol", "verify_points", "formulation")


@dataclass(frozen=True)
class SweepResult:
    """What a sweep left in ``out``: one row per point, in grid order (also in summary.json)."""

    out: Path
    rows: tuple = field(default_factory=tuple)

    @property
    def counts(self) -> dict:
        states = [r["state"] for r in self.rows]
        return {"points": len(self.rows), "done": states.count("done"), "failed": states.count("failed"),
                "pending": states.count("pending"), "ran": sum(1 for r in self.rows if r.get("ran")),
                "skipped": sum(1 for r in self.rows if r["state"] != "pending" and not r.get("ran"))}

    @property
    def ok(self) -> bool:
        return all(r["state"] == "done" for r in self.rows)

    @property
    def failed(self) -> list[dict]:
        return [r for r in self.rows if r["state"] == "failed"]

    @property
    def exit_code(self) -> int:
        return 0 if self.ok else 1

    @property
    def summary_csv(self) -> Path:
        return self.out / "summary.csv"

    @property
    def summary_json(self) -> Path:
        return self.out / "summary.json"


def sweep(factory, grid, *, out, solve_kwargs: dict | None = None, check=None, client=None,
          address: str | None = None, workers: int | None = None, retries: int = 3, resume: bool = True,
          retry_failed: bool = False, progress: bool = False,
          on_result: Callable[[dict], None] | None = None) -> SweepResult:
    """Solve ``factory(**point)`` for every point of ``grid`` on Dask; write each result at once.

    Parameters
    ----------
    factory : str, Example or callable
        An example name from ``cpet.examples.EXAMPLES`` (its grid, strategy, nlp and guess are the
        defaults; an example with its own runner, e.g. a maxmin, is run through ``reproduce``), an
        Example, or a callable ``factory(**point) -> Problem`` (it is pickled to the workers).
    grid : dict of lists or list of dicts
        The parameter grid, see ``points_from``.
    out : path
        Directory of the study: ``points/`` (one file per point), ``summary.csv``, ``summary.json``.
    solve_kwargs : dict, optional
        Passed to ``solve`` for every point: any of ``grid`` (a ControlGrid), ``strategy``, ``nlp``,
        ``guess``, ``tol``, ``verify_points``, ``formulation``.
    check : Solution or path, optional
        Instead of solving, verify this solution's decision values (e.g. tuned PID gains) at every
        point: a robustness study.  Only ``tol`` and ``verify_points`` apply then.
    client, address, workers : where to run, see ``connect`` (default: an embedded LocalCluster).
    retries : Dask retries of a task, and for the embedded cluster the times a task may be lost
        with a dying worker before its point is recorded as failed.
    resume : skip points whose file in ``out`` is a valid result of that point.
    retry_failed : with ``resume``, run points whose saved solve did not succeed again.
    progress : show a rich progress bar (off by default).
    on_result : called with each point's summary row as soon as its file is written.

    Returns
    -------
    SweepResult
        Every point's row; ``summary.csv`` and ``summary.json`` are written before returning, and
        also when the sweep is interrupted (the exception then propagates).
    """
    kind, settings = _settings(factory, solve_kwargs, check)
    points = points_from(grid)
    _check_names(factory, points)
    out = Path(out)
    manifest = _manifest(factory, kind, settings)
    _prepare(out, manifest, resume)
    tol = float(settings.get("tol", 1e-6))
    by_name = {point_name(p): p for p in points}
    rows: dict[str, dict] = {}
    for name, params in by_name.items():
        row = resumed(kind, out, name, params, retry_failed, tol) if resume else None
        if row is not None:
            rows[name] = row
    jobs = {name: (params,) for name, params in by_name.items() if name not in rows}
    log.info("sweep %s: %d points, %d done before, %d to run", manifest["factory"], len(points), len(rows), len(jobs))
    task = kind(factory, settings)
    try:
        with _progress(progress, len(points), len(rows)) as advance:
            def on_done(name, payload, error):
                rows[name] = store(kind, out, name, by_name[name], payload, error, tol)
                advance()
                if on_result is not None:
                    on_result(dict(rows[name]))

            if jobs:
                with connect(client, address, workers, retries=retries) as c:
                    run_tasks(c, task, jobs, retries=retries, on_done=on_done)
    finally:
        result = _finish(out, manifest, by_name, rows)
    return result


def _settings(factory, solve_kwargs, check) -> tuple[type, dict]:
    """Validate the solve settings; return the task kind and its settings."""
    kw = dict(solve_kwargs or {})
    allowed = ("tol", "verify_points") if check is not None else SOLVE_KEYS
    unknown = sorted(set(kw) - set(allowed))
    if unknown:
        raise OptionsError(f"solve_kwargs: unknown or inapplicable key(s) {unknown}; allowed here: {list(allowed)}.")
    if kw.get("grid") is not None and not isinstance(kw["grid"], ControlGrid):
        raise OptionsError(f"solve_kwargs['grid']: expected a ControlGrid, got {type(kw['grid']).__name__}.")
    _check_values(kw)
    ex = _resolve(factory)
    if check is not None:
        sol = check if isinstance(check, Solution) else Solution.load(check)
        if sol.grid is None:
            raise OptionsError(f"check: {sol.problem_name} is a discrete-time solution; a robustness check needs a "
                               "solution of a continuous-time problem (with a ControlGrid).")
        core = sol.z[: sol.z.size - sol.n_extra]
        names = {k: list(getattr(sol.names, k)) for k in ("states", "controls", "params")}
        return CheckTask, {**kw, "grid": sol.grid.to_dict(), "z": core.tolist(), "source": sol.problem_name,
                           "names": names}
    if ex is not None and (ex.maxmin is not None or ex.p_keyword is not None) and set(kw) - {"grid", "strategy", "nlp"}:
        raise OptionsError(f"solve_kwargs: example {ex.name!r} is solved by its own pipeline; only 'grid' (its p), "
                           f"'strategy' and 'nlp' apply, got {sorted(kw)}.")
    return SolveTask, kw


def _check_values(kw: dict) -> None:
    """Names and numbers of solve_kwargs checked before any cluster starts (as ``solve`` checks them)."""
    from ..nlp import BACKENDS
    from ..shooting import FORMULATIONS
    from ..strategies import STRATEGIES

    if isinstance(kw.get("strategy"), str) and kw["strategy"].lower() not in STRATEGIES:
        raise OptionsError(f"solve_kwargs['strategy']: unknown strategy {kw['strategy']!r}; use one of {sorted(STRATEGIES)}.")
    if isinstance(kw.get("nlp"), str) and kw["nlp"].lower() not in BACKENDS:
        raise OptionsError(f"solve_kwargs['nlp']: unknown backend {kw['nlp']!r}; use one of {sorted(BACKENDS)}.")
    if "formulation" in kw and kw["formulation"] not in FORMULATIONS:
        raise OptionsError(f"solve_kwargs['formulation']: got {kw['formulation']!r}; use one of {list(FORMULATIONS)}.")
    tol = kw.get("tol", 1e-6)
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.integer, np.floating)) or not (math.isfinite(tol) and tol > 0):
        raise OptionsError(f"solve_kwargs['tol']: got {tol!r}; give a positive feasibility tolerance such as 1e-6.")
    vp = kw.get("verify_points", 10_000)
    if isinstance(vp, bool) or not isinstance(vp, (int, np.integer)) or vp < 1:
        raise OptionsError(f"solve_kwargs['verify_points']: got {vp!r}; give an integer ≥ 1 (default 10000).")


def _resolve(factory):
    """The Example behind ``factory`` (None for a plain callable); a clear error otherwise."""
    ex = example_of(factory)
    if ex is None and not callable(factory):
        raise OptionsError(f"factory: expected an example name, an Example or a callable returning a Problem, "
                           f"got {factory!r}.")
    return ex


def _check_names(factory, points) -> None:
    """Every parameter must be a keyword of the factory (unless it takes **kwargs)."""
    import inspect

    ex = example_of(factory)
    fn = ex.factory if ex is not None else factory
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return
    if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
        return
    allowed = {n for n, p in sig.parameters.items() if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)}
    unknown = sorted({k for p in points for k in p} - allowed)
    if unknown:
        label = f"example {ex.name!r}" if ex is not None else getattr(fn, "__qualname__", repr(fn))
        raise OptionsError(f"grid: {label} takes no parameter(s) {unknown}; it takes {sorted(allowed)}.")


def _describe(v):
    """A stable JSON description of a setting (for sweep.json)."""
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_describe(x) for x in (v.tolist() if isinstance(v, np.ndarray) else v)]
    if isinstance(v, dict):
        return {str(k): _describe(x) for k, x in v.items()}
    if isinstance(v, ControlGrid):
        return {"ControlGrid": list(v.key())}
    if isinstance(v, Solution):
        return {"Solution": v.problem_name, "z": v.z.tolist()}
    if hasattr(v, "settings") and callable(v.settings):
        return {type(v).__name__: _describe({k: x for k, x in v.settings().items() if not callable(x)})}
    name = getattr(v, "__qualname__", None)
    return f"{getattr(v, '__module__', '')}.{name}" if name else type(v).__name__


def _manifest(factory, kind, settings) -> dict:
    ex = example_of(factory)
    fac = f"example:{ex.name}" if ex is not None else _describe(factory)
    m = {"format": FORMAT, "version": VERSION, "kind": kind.kind, "factory": fac, "settings": _describe(settings)}
    return json.loads(json.dumps(m))


def _prepare(out: Path, manifest: dict, resume: bool) -> None:
    """Create ``out/points``; refuse to resume into a directory of a different sweep."""
    path = out / "sweep.json"
    if resume and path.exists():
        try:
            old = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            old = None
        if old != manifest:
            raise OptionsError(f"out: {out} holds a different sweep (sweep.json: {json.dumps(old)[:300]}); "
                             "give a new directory, or pass resume=False to run every point again here.")
    (out / "points").mkdir(parents=True, exist_ok=True)
    write_atomic(path, json.dumps(manifest, indent=1))


@contextlib.contextmanager
def _progress(enabled: bool, total: int, completed: int):
    """Yield ``advance()``; with ``enabled`` it drives a rich progress bar."""
    if not enabled:
        yield lambda: None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn()) as bar:
        task = bar.add_task("sweep", total=total, completed=completed)
        yield lambda: bar.advance(task)


def _finish(out: Path, manifest: dict, by_name: dict, rows: dict) -> SweepResult:
    """Write summary.json and summary.csv (every point, pending ones included)."""
    ordered = []
    for name, params in by_name.items():
        row = rows.get(name) or {"name": name, "params": json.loads(canonical(params)), "state": "pending",
                                 "ran": False, "success": False, "error": "not run (the sweep was interrupted)"}
        ordered.append(jsonable({**dict.fromkeys(ROW_FIELDS), **row}))
    result = SweepResult(out=out, rows=tuple(ordered))
    summary = {"format": f"{FORMAT}-summary", "version": VERSION, "sweep": manifest, "counts": result.counts,
               "points": ordered}
    write_atomic(result.summary_json, json.dumps(summary, indent=1))
    write_atomic(result.summary_csv, csv_text(ordered))
    log.info("sweep summary %s: %s", result.summary_json, result.counts)
    return result
