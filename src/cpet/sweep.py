"""Batch solving on Dask: every point of a parameter grid is one task, nothing lost.

``sweep(factory, grid, out=DIR)`` builds one Problem per point of a parameter
grid (``factory(**point)``), solves it on a Dask cluster, and writes each
finished point's Solution at once, atomically, to ``DIR/points/NAME.json``
(NAME is made from the point's parameters plus a short hash, so it is a safe
file name and unique).  At the end ``DIR/summary.csv`` and
``DIR/summary.json`` list every point with its state:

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
import csv
import hashlib
import io
import itertools
import json
import logging
import math
import os
import re
import sys
import tempfile
import time
import traceback
import uuid
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from .errors import ProblemError, SolutionFileError
from .grid import ControlGrid
from .solution import Solution

__all__ = ["sweep", "SweepResult", "points_from", "point_name", "connect", "run_tasks", "run_cli"]

log = logging.getLogger(__name__)

FORMAT, VERSION = "cpet-sweep", 1
SOLVE_KEYS = ("grid", "strategy", "nlp", "guess", "tol", "verify_points")
ROW_FIELDS = ("name", "state", "ran", "status", "success", "value", "cost", "max_violation",
              "T", "nit", "seconds", "worker", "error", "file")


# -- points and their names -----------------------------------------------------------
def _plain(value, where: str):
    """A JSON value for a parameter value (tuples and arrays become lists)."""
    if isinstance(value, (bool, str)) or value is None:
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(float(value)):
            raise ValueError(f"{where}: {value!r} is not finite; give finite numbers.")
        return float(value)
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v, where) for v in (value.tolist() if isinstance(value, np.ndarray) else value)]
    raise ValueError(f"{where}: {value!r} ({type(value).__name__}) cannot be recorded; "
                     "give numbers, strings, booleans or lists of them.")


def _canonical(params: Mapping) -> str:
    return json.dumps({k: _plain(v, f"grid[{k!r}]") for k, v in params.items()}, sort_keys=True)


def points_from(grid) -> list[dict]:
    """The points of a parameter grid.

    Parameters
    ----------
    grid : dict or list of dict
        ``{name: [values]}`` gives the Cartesian product of the value lists (in
        the order the names are given; ``{}`` is one point with the defaults);
        a list of dicts gives exactly those points.

    Returns
    -------
    list of dict, one per point.  Duplicate points are a ValueError.
    """
    if isinstance(grid, Mapping):
        lists = {}
        for name, values in grid.items():
            if not isinstance(name, str) or not name:
                raise ValueError(f"grid: parameter names must be non-empty strings, got {name!r}.")
            if isinstance(values, (str, bytes, Mapping)) or not hasattr(values, "__iter__"):
                raise ValueError(f"grid[{name!r}]: give a list of values, e.g. {{{name!r}: [1.0, 2.0]}}; got {values!r}.")
            lists[name] = list(values)
            if not lists[name]:
                raise ValueError(f"grid[{name!r}]: the list of values is empty; give at least one value.")
        points = [dict(zip(lists, combo)) for combo in itertools.product(*lists.values())]
    elif isinstance(grid, (list, tuple)) and grid:
        if not all(isinstance(p, Mapping) and all(isinstance(k, str) and k for k in p) for p in grid):
            raise ValueError("grid: a list grid must hold dicts {name: value} with string names.")
        points = [dict(p) for p in grid]
    else:
        raise ValueError(f"grid: give {{name: [values]}} or a non-empty list of dicts, got {grid!r}.")
    seen: dict[str, dict] = {}
    for p in points:
        key = _canonical(p)
        if key in seen:
            raise ValueError(f"grid: the point {p} appears twice; each point must be unique.")
        seen[key] = p
    return points


def point_name(params: Mapping) -> str:
    """A safe, unique file name stem for a point, e.g. ``T=2.5_x0=1,0-3f9a1c2b``."""
    plain = json.loads(_canonical(params))
    parts = []
    for k in params:
        v = plain[k]
        text = ",".join(json.dumps(x) for x in v) if isinstance(v, list) else (v if isinstance(v, str) else json.dumps(v))
        parts.append(f"{k}={text}")
    readable = re.sub(r"[^A-Za-z0-9._,=+-]", "_", "_".join(parts))[:80].strip("._") or "default"
    digest = hashlib.sha1(_canonical(params).encode()).hexdigest()[:8]
    return f"{readable}-{digest}"


# -- the cluster -------------------------------------------------------------------------
@contextlib.contextmanager
def connect(client=None, address: str | None = None, workers: int | None = None, *, retries: int = 3):
    """Yield a ``distributed.Client``: the one given, one for ``address``, or an embedded LocalCluster.

    Parameters
    ----------
    client : an existing Client (not closed here).
    address : scheduler address such as ``tcp://host:8786``.
    workers : worker processes of the embedded cluster (default: CPU count), one thread each.
    retries : how often the embedded scheduler may lose a task with a dying worker before it
        gives up on that task (``distributed.scheduler.allowed-failures``).
    """
    if client is not None and address is not None:
        raise ValueError("client and address: give one of them (an existing Client, or a scheduler address).")
    if workers is not None and (client is not None or address is not None):
        raise ValueError("workers: only applies to the embedded LocalCluster; drop it when passing client or address.")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers: got {workers!r}; give an integer ≥ 1 (worker processes).")
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("cpet.sweep needs Dask: pip install 'cpet[dask]'.") from exc
    if client is not None:
        yield client
        return
    if address is not None:
        with Client(address, timeout="60s") as c:
            yield c
        return
    n = workers or os.cpu_count() or 1
    with dask.config.set({"distributed.scheduler.allowed-failures": int(retries)}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
    log.info("started a LocalCluster with %d worker processes", n)
    try:
        with Client(cluster) as c:
            yield c
    finally:
        cluster.close()


def run_tasks(client, fn: Callable, jobs: Mapping[str, tuple], *, retries: int, on_done: Callable) -> None:
    """Run ``fn(*args)`` for every job on the cluster; ``on_done(name, result, error)`` as each ends.

    ``error`` is the exception of a task Dask could not complete (a ``KilledWorker``
    after its worker died more than the allowed times, a lost connection); every
    job ends in exactly one call.  On any exception (KeyboardInterrupt included)
    the unfinished tasks are cancelled and the exception propagates.
    """
    from distributed import as_completed

    token = uuid.uuid4().hex[:8]
    futures = {client.submit(fn, *args, key=f"cpet-{name}-{token}", retries=retries, pure=False): name
               for name, args in jobs.items()}
    try:
        for fut in as_completed(futures):
            try:
                result, error = fut.result(), None
            except Exception as exc:  # noqa: BLE001 - a task Dask gave up on is recorded, not raised
                result, error = None, exc
            on_done(futures[fut], result, error)
            fut.release()
    finally:
        pending = [f for f in futures if not f.done()]
        if pending:
            client.cancel(pending)


# -- what runs on a worker ----------------------------------------------------------------
def _worker_address() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return "local"


def _error(exc: BaseException) -> dict:
    return {"type": type(exc).__name__, "message": str(exc),
            "traceback": "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))}


def _example(factory):
    from .examples import Example, get

    if isinstance(factory, str):
        return get(factory)
    return factory if isinstance(factory, Example) else None


@dataclass(frozen=True)
class _Task:
    """One point's work, run on a worker: build the Problem, then ``work`` it; never raises."""

    factory: Any
    settings: dict

    def __call__(self, params: dict) -> dict:
        start = time.perf_counter()
        try:
            payload = self.work(params)
        except Exception as exc:  # noqa: BLE001 - the error is the result of this point
            payload = {"error": _error(exc)}
        return {**payload, "seconds": time.perf_counter() - start, "worker": _worker_address()}

    def problem(self, params: dict):
        ex = _example(self.factory)
        return ex.problem(**params) if ex is not None else self.factory(**params)


class _Solve(_Task):
    """Solve the point's Problem; the payload is the finished result file's text and summary row.

    The JSON is encoded here, on the worker, so the client only writes bytes: encoding a
    long trajectory on the client would serialize the sweep (measured in
    benchmarks/sweep_throughput.py).
    """

    kind = "solve"

    def work(self, params: dict) -> dict:
        from .solve import solve

        ex, kw = _example(self.factory), dict(self.settings)
        if ex is not None and ex.runner is not None:
            grid = kw.pop("grid", None)
            record, sol = ex.reproduce(p=None if grid is None else grid.p, **kw, **params)
            value = float(record["value"])
        else:
            if ex is not None:
                kw = {"grid": ex.grid, "strategy": ex.strategy, "nlp": ex.nlp, "guess": ex.guess, **kw}
            sol = solve(self.problem(params), **kw)
            value = float(sol.cost)
        plain = json.loads(_canonical(params))
        sol = replace(sol, extra={**sol.extra, "sweep": {"params": plain, "value": value}})
        return {"text": json.dumps(sol.to_dict(), allow_nan=True), "row": _solution_row(sol, value)}


class _Check(_Task):
    """Verify fixed decision values (``settings['z']`` on ``settings['grid']``) at the point: no solve."""

    kind = "check"

    def work(self, params: dict) -> dict:
        from .verify import verify

        problem = self.problem(params)
        names = {k: list(getattr(problem, k)) for k in ("states", "controls", "params")}
        tuned = {k: list(self.settings["names"].get(k, [])) for k in names}
        if names != tuned:
            raise ProblemError(f"check: the tuned solution ({self.settings['source']}: {tuned}) is not a solution of "
                               f"this problem ({problem.name}: {names}); check a solution of the same example.")
        layout = ControlGrid(**self.settings["grid"]).layout(problem)
        z = np.asarray(self.settings["z"], dtype=float)
        if z.size != layout.n:
            raise ProblemError(f"check: the tuned solution has {z.size} decision values, the problem at "
                               f"{params} has {layout.n}; check a solution of the same problem structure.")
        ver = verify(problem, layout, z, points_per_unit=self.settings.get("verify_points", 10_000))
        return {"check": json.loads(json.dumps(_jsonable(ver)))}


def _jsonable(v):
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_jsonable(x) for x in (v.tolist() if isinstance(v, np.ndarray) else v)]
    if isinstance(v, (np.floating, float)):
        return float(v) if math.isfinite(float(v)) else repr(float(v))
    return v.item() if isinstance(v, np.generic) else v


# -- what the client stores and reads back -------------------------------------------------
def _write_atomic(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _solution_row(sol: Solution, value: float) -> dict:
    ok = sol.success
    return {"state": "done" if ok else "failed", "status": sol.status.name, "success": ok, "value": value,
            "cost": sol.cost, "max_violation": sol.max_violation, "T": sol.T, "nit": sol.nit,
            "error": "" if ok else f"{sol.status.name}: {sol.message or sol.status.value}"}


def _check_row(ver: dict, tol: float) -> dict:
    from .strategies.base import worst_constraint

    mv = float(ver.get("max_violation", math.nan))
    name, _, t = worst_constraint(ver)
    ok = bool(mv <= tol)
    return {"state": "done", "status": "FEASIBLE" if ok else "VIOLATED", "success": ok, "value": mv,
            "cost": ver.get("cost"), "max_violation": mv, "worst": name, "worst_t": t, "error": ""}


def _store(kind, out: Path, name: str, params: dict, payload: dict | None, error, tol: float) -> dict:
    """Write one finished point (result file, or error file) and return its summary row."""
    points = out / "points"
    plain = json.loads(_canonical(params))
    base = {"name": name, "params": plain, "ran": True}
    if error is not None:
        payload = {"error": _error(error)}
    base.update(seconds=payload.get("seconds"), worker=payload.get("worker", ""))
    err_path = points / f"{name}.error.json"
    if "error" in payload:
        _write_atomic(err_path, json.dumps({"format": f"{FORMAT}-error", "params": plain, **payload}, indent=1))
        e = payload["error"]
        log.warning("point %s failed: %s: %s", name, e["type"], e["message"])
        return {**base, "state": "failed", "status": "ERROR", "success": False,
                "error": f"{e['type']}: {e['message']}", "file": str(err_path.relative_to(out))}
    path = points / f"{name}.json"
    if kind is _Check:
        _write_atomic(path, json.dumps({"format": "cpet-check", "version": VERSION, "params": plain,
                                        "verification": payload["check"]}))
        row = _check_row(payload["check"], tol)
    else:
        _write_atomic(path, payload["text"])
        row = payload["row"]
    with contextlib.suppress(FileNotFoundError):
        err_path.unlink()
    return {**base, **row, "file": str(path.relative_to(out))}


def _resumed(kind, out: Path, name: str, params: dict, retry_failed: bool, tol: float) -> dict | None:
    """The row of a point already done in ``out``, or None if it must run (missing or damaged file)."""
    path = out / "points" / f"{name}.json"
    if not path.exists():
        return None
    plain = json.loads(_canonical(params))
    try:
        if kind is _Check:
            data = json.loads(path.read_text())
            if data.get("format") != "cpet-check" or data.get("params") != plain:
                raise SolutionFileError(f"{path}: not the check record of {plain}")
            row = _check_row(data["verification"], tol)
        else:
            sol = Solution.load(path)
            info = sol.extra.get("sweep", {})
            if info.get("params") != plain:
                raise SolutionFileError(f"{path}: holds the point {info.get('params')}, not {plain}")
            row = _solution_row(sol, float(info.get("value", sol.cost)))
    except (SolutionFileError, ValueError, KeyError, TypeError) as exc:
        aside = path.with_name(path.name + ".damaged")
        os.replace(path, aside)
        log.warning("point %s: %s; moved to %s and running it again", name, exc, aside.name)
        return None
    if retry_failed and not row["success"]:
        return None
    return {"name": name, "params": plain, "ran": False, "seconds": None, "worker": "", **row,
            "file": str(path.relative_to(out))}


# -- the sweep ------------------------------------------------------------------------------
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
        ``guess``, ``tol``, ``verify_points``.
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
        row = _resumed(kind, out, name, params, retry_failed, tol) if resume else None
        if row is not None:
            rows[name] = row
    jobs = {name: (params,) for name, params in by_name.items() if name not in rows}
    log.info("sweep %s: %d points, %d done before, %d to run", manifest["factory"], len(points), len(rows), len(jobs))
    task = kind(factory, settings)
    try:
        with _progress(progress, len(points), len(rows)) as advance:
            def on_done(name, payload, error):
                rows[name] = _store(kind, out, name, by_name[name], payload, error, tol)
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
        raise ProblemError(f"solve_kwargs: unknown or inapplicable key(s) {unknown}; allowed here: {list(allowed)}.")
    if kw.get("grid") is not None and not isinstance(kw["grid"], ControlGrid):
        raise ProblemError(f"solve_kwargs['grid']: expected a ControlGrid, got {type(kw['grid']).__name__}.")
    _check_values(kw)
    ex = _resolve(factory)
    if check is not None:
        sol = check if isinstance(check, Solution) else Solution.load(check)
        core = sol.z[: sol.z.size - sol.n_extra]
        names = {k: list(sol.names.get(k, [])) for k in ("states", "controls", "params")}
        return _Check, {**kw, "grid": dict(sol.grid), "z": core.tolist(), "source": sol.problem_name, "names": names}
    if ex is not None and ex.runner is not None and set(kw) - {"grid", "strategy", "nlp"}:
        raise ProblemError(f"solve_kwargs: example {ex.name!r} runs its own solver; only 'grid' (its p), "
                           f"'strategy' and 'nlp' apply, got {sorted(kw)}.")
    return _Solve, kw


def _check_values(kw: dict) -> None:
    """Names and numbers of solve_kwargs checked before any cluster starts (as ``solve`` checks them)."""
    from .strategies import table

    if isinstance(kw.get("strategy"), str) and kw["strategy"].lower() not in table():
        raise ProblemError(f"solve_kwargs['strategy']: unknown strategy {kw['strategy']!r}; use one of {sorted(table())}.")
    if isinstance(kw.get("nlp"), str) and kw["nlp"].lower() not in ("slsqp", "ipopt"):
        raise ProblemError(f"solve_kwargs['nlp']: unknown backend {kw['nlp']!r}; use one of ['ipopt', 'slsqp'].")
    tol = kw.get("tol", 1e-6)
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.integer, np.floating)) or not (math.isfinite(tol) and tol > 0):
        raise ProblemError(f"solve_kwargs['tol']: got {tol!r}; give a positive feasibility tolerance such as 1e-6.")
    vp = kw.get("verify_points", 10_000)
    if isinstance(vp, bool) or not isinstance(vp, (int, np.integer)) or vp < 1:
        raise ProblemError(f"solve_kwargs['verify_points']: got {vp!r}; give an integer ≥ 1 (default 10000).")


def _resolve(factory):
    """The Example behind ``factory`` (None for a plain callable); a clear error otherwise."""
    ex = _example(factory)
    if ex is None and not callable(factory):
        raise ProblemError(f"factory: expected an example name, an Example or a callable returning a Problem, "
                           f"got {factory!r}.")
    return ex


def _check_names(factory, points) -> None:
    """Every parameter must be a keyword of the factory (unless it takes **kwargs)."""
    import inspect

    ex = _example(factory)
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
        raise ProblemError(f"grid: {label} takes no parameter(s) {unknown}; it takes {sorted(allowed)}.")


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
    ex = _example(factory)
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
            raise ValueError(f"out: {out} holds a different sweep (sweep.json: {json.dumps(old)[:300]}); "
                             "give a new directory, or pass resume=False to run every point again here.")
    (out / "points").mkdir(parents=True, exist_ok=True)
    _write_atomic(path, json.dumps(manifest, indent=1))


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
        row = rows.get(name) or {"name": name, "params": json.loads(_canonical(params)), "state": "pending",
                                 "ran": False, "success": False, "error": "not run (the sweep was interrupted)"}
        ordered.append(_jsonable({**dict.fromkeys(ROW_FIELDS), **row}))
    result = SweepResult(out=out, rows=tuple(ordered))
    summary = {"format": f"{FORMAT}-summary", "version": VERSION, "sweep": manifest, "counts": result.counts,
               "points": ordered}
    _write_atomic(result.summary_json, json.dumps(summary, indent=1))
    _write_atomic(result.summary_csv, _csv(ordered))
    log.info("sweep summary %s: %s", result.summary_json, result.counts)
    return result


def _csv(rows: list[dict]) -> str:
    names = list(dict.fromkeys(k for r in rows for k in r["params"]))
    extra = list(dict.fromkeys(k for r in rows for k in r if k not in ROW_FIELDS and k != "params"))
    columns = [f"param.{n}" if n in ROW_FIELDS or n in extra else n for n in names] + list(ROW_FIELDS) + extra
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(columns)
    for r in rows:
        values = [r["params"].get(n) for n in names] + [r.get(k) for k in ROW_FIELDS] + [r.get(k) for k in extra]
        writer.writerow(["" if v is None else json.dumps(v) if isinstance(v, list) else v for v in values])
    return buf.getvalue()


# -- the command ------------------------------------------------------------------------------
def _parse_value(v):
    """A command-line value: JSON when it parses (1, 0.5, true, [1, 0]), the string otherwise."""
    if not isinstance(v, str):
        return v
    try:
        return json.loads(v)
    except json.JSONDecodeError:
        return v


def run_cli(example: str, params: dict[str, list], workers: int | None, address: str | None, out: str) -> int:
    """``cpet sweep EXAMPLE --param NAME=V1,V2 ... [--workers N] [--address A] --out DIR``.

    Values given as strings are parsed as JSON numbers/lists where possible.  Shows a progress
    bar when stdout is a terminal.  Returns the exit code: 0 every point done, 1 some failed (or
    the sweep was interrupted: 130), 2 bad input.
    """
    from rich.console import Console

    err = Console(stderr=True)
    try:
        grid = {name: [_parse_value(v) for v in values] for name, values in dict(params).items()}
        result = sweep(example, grid, out=out, workers=workers, address=address, progress=sys.stdout.isatty())
    except (ProblemError, ValueError, OSError) as exc:
        err.print(f"cpet sweep: {exc}", markup=False, highlight=False)
        return 2
    except KeyboardInterrupt:
        err.print(f"cpet sweep: interrupted; finished points are in {out}, run the same command to resume.",
                  markup=False, highlight=False)
        return 130
    c = result.counts
    Console().print(f"{c['points']} points: {c['done']} done, {c['failed']} failed "
                    f"({c['ran']} run now, {c['skipped']} from before); summary {result.summary_csv}",
                    markup=False, highlight=False)
    for row in result.failed:
        err.print(f"  failed {row['name']}: {row['error']}", markup=False, highlight=False)
    return result.exit_code
