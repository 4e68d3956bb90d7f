"""solve(problem, grid, strategy, nlp) -> Solution: the pipeline in one call."""

from __future__ import annotations

import logging
import time
from typing import Callable

import numpy as np

from .errors import ProblemError, SolveError
from .evaluate import Evaluator
from .grid import ControlGrid
from .nlp import NLP, backend
from .problem import Problem
from .solution import Solution, Status
from .strategies import strategy_from
from .verify import verify as _verify

__all__ = ["solve", "Run"]

log = logging.getLogger(__name__)


class Run:
    """What a strategy's outer loop works with: NLP solves, verify(), the record of steps."""

    def __init__(self, problem, layout, evaluator, nlp, z0, lbz, ubz, tol, verify_points, callback):
        self.problem, self.layout, self.evaluator = problem, layout, evaluator
        self.backend, self.z0, self.lbz, self.ubz = nlp, z0, lbz, ubz
        self.tol, self.verify_points, self.callback = tol, verify_points, callback
        self.rows: list[dict] = []
        self.nit = 0
        self.best: tuple | None = None  # (z, w) of the last step that verified feasible
        self.verify_seconds = 0.0

    @property
    def fs(self):
        return self.evaluator.fs

    def solve_nlp(self, w, z0, lbz=None, ubz=None):
        lbg, ubg = self.fs.bounds_g
        nlp = NLP(self.evaluator, np.asarray(w, dtype=float), np.asarray(z0, dtype=float),
                  self.lbz if lbz is None else lbz, self.ubz if ubz is None else ubz, lbg, ubg,
                  scale=self.layout.typical())
        res = self.backend.solve(nlp)
        self.nit += res.nit
        return res

    def verify(self, z) -> dict:
        start = time.perf_counter()
        out = _verify(self.problem, self.layout, z, points_per_unit=self.verify_points)
        self.verify_seconds += time.perf_counter() - start
        return out

    def record(self, **row) -> None:
        row = {"step": len(self.rows) + 1, **row}
        self.rows.append(row)
        log.info("outer step %s", row)
        if self.callback is not None:
            self.callback(dict(row))


def solve(
    problem: Problem,
    grid: ControlGrid | None = None,
    strategy=None,
    nlp="slsqp",
    *,
    guess=None,
    tol: float = 1e-6,
    verify_points: int = 10_000,
    callback: Callable[[dict], None] | None = None,
    throw: bool = False,
) -> Solution:
    """Solve an optimal control problem by control parameterization.

    Parameters
    ----------
    problem : the Problem.
    grid : ControlGrid (default: 10 intervals, piecewise constant, time scaling on).
    strategy : "direct", "transcription", "penalty", "exact-penalty", a Strategy, or None
        (direct without continuous constraints, exact penalty with them).
    nlp : "slsqp" (default), "ipopt", or a backend object.
    guess : initial control: a constant, a function u(t), or an earlier Solution.
    tol : feasibility tolerance of verify() for success.
    verify_points : dense-grid points per unit of scaled time in verify().
    callback : called with each outer step's row (dict).
    throw : raise SolveError (carrying the Solution) unless the solve succeeds.
    """
    if not isinstance(problem, Problem):
        raise ProblemError(f"problem: expected a cpet Problem, got {type(problem).__name__}.")
    grid = ControlGrid() if grid is None else grid
    if not isinstance(grid, ControlGrid):
        raise ProblemError(f"grid: expected a ControlGrid, got {type(grid).__name__}.")
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.integer, np.floating)) or not (np.isfinite(tol) and tol > 0):
        raise ProblemError(f"tol: got {tol!r}; give a positive feasibility tolerance such as 1e-6.")
    if isinstance(verify_points, bool) or not isinstance(verify_points, (int, np.integer)) or verify_points < 1:
        raise ProblemError(f"verify_points: got {verify_points!r}; give an integer ≥ 1 (dense-grid points per unit "
                           "of scaled time, default 10000).")
    if callback is not None and not callable(callback):
        raise ProblemError(f"callback: got {type(callback).__name__}; give a function of one outer-step row (dict), or None.")
    strat = strategy_from(strategy, problem)
    backend_ = backend(nlp)
    layout = grid.layout(problem, strat.n_extra)
    t0 = time.perf_counter()
    fs = strat.functionals(layout)
    evaluator = Evaluator(fs)
    build = time.perf_counter() - t0
    elo, ehi, eguess = strat.extra_bounds()
    lbz, ubz = layout.bounds()
    lbz[layout.slices["extra"]], ubz[layout.slices["extra"]] = elo, ehi
    z0 = layout.initial_guess(guess, extra=eguess)
    run = Run(problem, layout, evaluator, backend_, z0, lbz, ubz, tol, verify_points, callback)
    t1 = time.perf_counter()
    try:
        z, w, status, message = strat.run(run)
    except KeyboardInterrupt:
        z, w = run.best if run.best is not None else (z0, np.zeros(fs.n_w))
        status, message = Status.INTERRUPTED, "interrupted by the user; the last verified iterate is kept"
    solve_s = time.perf_counter() - t1
    sol = _solution(run, strat, backend_, z, w, status, message, {"build": build, "solve": solve_s})
    if throw and not sol.success:
        raise SolveError(f"{problem.name}: {sol.status.value} ({sol.message})", sol)
    return sol


def _solution(run: Run, strat, backend_, z, w, status, message, timing) -> Solution:
    """Assemble the frozen record: trajectory, costate and the final verify() report."""
    layout, pb, ev = run.layout, run.problem, run.evaluator
    t_start = time.perf_counter()
    ver = run.verify(z)
    timing["verify"] = run.verify_seconds
    t, x, _ = ev.trajectory(z, w)
    costate = ev.costate(z, w)
    F = ev.values(z, w)
    u = layout.control_at(z, t).T
    timing["postprocess"] = time.perf_counter() - t_start
    names = {
        "states": list(pb.states),
        "controls": list(pb.controls),
        "params": list(pb.params),
        "path": [g.name for g in pb.path],
        "functionals": ev.fs.output_names,
    }
    grid = layout.grid
    return Solution(
        status=status,
        message=message,
        cost=float(_user_cost(ver, F)),
        z=np.asarray(z, dtype=float),
        sigma=layout.sigma_matrix(z),
        theta=layout.theta(z),
        switching_times=layout.switching_times(z),
        params=np.asarray(z[layout.slices["params"]], dtype=float),
        t=t,
        x=x,
        u=u,
        costate=costate,
        violation={k: dict(v) for k, v in ver.get("constraints", {}).items()},
        outer=run.rows,
        nit=run.nit,
        nfev=ev.nfev + ev.njev,
        timing=timing,
        names=names,
        strategy=strat.name,
        nlp=backend_.name,
        grid={"p": grid.p, "family": grid.family, "time_scaling": grid.time_scaling, "steps": grid.steps, "scheme": grid.scheme},
        verification=ver,
        extra={"strategy_settings": _plain(strat.settings()), "w": np.asarray(w, dtype=float), "functionals": F,
               "evaluations": {"values": ev.nfev, "gradients": ev.njev}},
        n_extra=layout.slices["extra"].stop - layout.slices["extra"].start,
        problem_name=pb.name,
        problem=pb,
    )


def _user_cost(ver: dict, F: np.ndarray) -> float:
    """The user's cost J recomputed by verify() (independent of the strategy's objective)."""
    return ver["cost"] if np.isfinite(ver.get("cost", np.nan)) else F[0]


def _plain(d: dict) -> dict:
    return {k: (v if isinstance(v, (int, float, str, bool, type(None))) else repr(v)) for k, v in d.items()}
