"""solve(problem, grid, strategy, nlp) -> Solution: the pipeline in one call.

``solve`` checks its inputs, resolves the strategy and the backend from their
registries, and runs the start pipeline (``cpet.starts``); each start compiles the
functionals (``Evaluator``), builds the strategy's :class:`Context`, lets the strategy
run its outer loop, and assembles the frozen Solution with the final verify().
"""

from __future__ import annotations

import logging
import time
from typing import Callable

import numpy as np

from . import interrupts
from .errors import OptionsError, ProblemError, SolveError
from .evaluate import Evaluator
from .grid import ControlGrid
from .guess import initial_z
from .nlp import NLP, NLPStatus, backend
from .problem import Problem
from .records import Names, OuterStep, Timing
from .shooting import formulated
from .solution import Solution, Status
from .strategies import Strategy, strategy_from
from .strategies.base import Outcome
from .verification import Verification
from .verify import verify as _verify

__all__ = ["solve", "solve_once", "run_strategy", "SolveContext"]

log = logging.getLogger(__name__)
#: A solve starting within this distance (in typical magnitudes) of the previous solve's point
#: on the same functionals is warm-started with that solve's multipliers.
WARM_RADIUS = 0.1


class SolveContext:
    """The :class:`cpet.strategies.Context` of one strategy run: NLP solves, the judge, the record.

    ``judge(z)`` returns the Verification of z (verify() for continuous problems, the exact
    check for discrete ones); ``scale`` is the typical magnitude of each z entry.
    """

    def __init__(self, problem, layout, evaluator, nlp, z0, lbz, ubz, tol, judge, scale, callback, label=""):
        self.problem, self.layout, self.evaluator = problem, layout, evaluator
        self.backend, self.z0, self.lbz, self.ubz = nlp, z0, lbz, ubz
        self.tol, self._judge, self.scale, self.callback, self.label = tol, judge, scale, callback, label
        self.data = evaluator.data
        self._steps: list[OuterStep] = []
        self.nit = 0
        self.best: tuple | None = None   # (z, w, Verification or None) of the last step that verified feasible
        self.verify_seconds = 0.0
        self.partial: tuple | None = None   # (z, w) where an interrupted NLP stopped (not verified)
        self._judged: tuple | None = None   # (z, Verification) of the last verify()
        self._last: tuple | None = None     # (evaluator, NLPResult) of the last solve that reported multipliers

    @property
    def steps(self) -> tuple:
        return tuple(self._steps)

    def solve_nlp(self, w, z0, *, lbz=None, ubz=None, data=None, evaluator=None, maxiter=None):
        interrupts.check()
        ev = self.evaluator if evaluator is None else evaluator
        lbg, ubg = ev.fs.bounds_g
        z0 = np.asarray(z0, dtype=float)
        lam_z0, lam_g0, lam_lifted0 = self._multipliers(ev, z0)
        nlp = NLP(ev, np.asarray(w, dtype=float), z0,
                  self.lbz if lbz is None else lbz, self.ubz if ubz is None else ubz, lbg, ubg,
                  scale=self.scale, data=data, lam_z0=lam_z0, lam_g0=lam_g0, lam_lifted0=lam_lifted0,
                  maxiter=maxiter)
        res = self.backend.solve(nlp)
        self.nit += res.nit
        self._last = (ev, res) if res.lam_z is not None and res.lam_g is not None else None
        if res.status is NLPStatus.INTERRUPTED:   # Ctrl-C: no verify() of this iterate, the run ends
            if ev is self.evaluator:
                self.partial = (np.array(res.z, dtype=float), np.asarray(w, dtype=float))
            raise KeyboardInterrupt
        return res

    def _multipliers(self, ev, z0):
        """The multipliers of the previous solve when this one resumes from (near) its point on the
        same functionals, within WARM_RADIUS of the typical magnitudes (a warm start of a backend
        that reports multipliers), else (None, None, None)."""
        if self._last is None or self._last[0] is not ev:
            return None, None, None
        D = np.ones_like(z0) if self.scale is None else np.asarray(self.scale, dtype=float)
        if np.max(np.abs(z0 - self._last[1].z) / D, initial=0.0) > WARM_RADIUS:
            return None, None, None
        return self._last[1].lam_z, self._last[1].lam_g, self._last[1].lam_lifted

    def verify(self, z):
        """The judge's Verification of ``z``; the same z twice in a row is judged once (the final
        verify() of an iterate the strategy has just verified costs nothing)."""
        interrupts.check()
        z = np.array(z, dtype=float)
        if self._judged is not None and np.array_equal(self._judged[0], z):
            return self._judged[1]
        start = time.perf_counter()
        out = self._judge(z)
        self.verify_seconds += time.perf_counter() - start
        self._judged = (z, out)
        return out

    def certify(self, z):
        """The judge's full record of ``z`` (the final verify() of a Solution): ``verify(z)``, unless the
        judge screens (``cpet.screen.ScreenedJudge``), whose ``certify`` gives verify()'s full record."""
        full = getattr(self._judge, "certify", None)
        if full is None:
            return self.verify(z)
        interrupts.check()
        z = np.array(z, dtype=float)
        start = time.perf_counter()
        out = full(z)
        self.verify_seconds += time.perf_counter() - start
        self._judged = (z, out)
        return out

    def record(self, step: OuterStep) -> None:
        if self.label:
            from dataclasses import replace

            step = replace(step, label=self.label)
        self._steps.append(step)
        log.info("outer step %d: %s", step.step, step.as_row())
        if self.callback is not None:
            self.callback(step)

    def keep(self, z, w, ver=None) -> None:
        self.best = (np.array(z, dtype=float), np.array(w, dtype=float), ver)


def solve(problem: Problem, grid: ControlGrid | None = None, strategy=None, nlp="slsqp", *, guess=None,
          tol: float = 1e-6, verify_points: int = 10_000, callback: Callable[[OuterStep], None] | None = None,
          throw: bool = False, starts=None, client=None, inner_check: str = "screened",
          formulation: str = "auto") -> Solution:
    """Solve an optimal control problem by control parameterization.

    Parameters
    ----------
    problem : the Problem.
    grid : ControlGrid (default: 10 intervals, piecewise constant, time scaling on).
    strategy : "direct", "transcription", "penalty", "exact-penalty", "pointwise", a Strategy, or None
        (direct without continuous constraints, exact penalty with them).
    nlp : "slsqp" (default), "ipopt", or a backend object.
    guess : initial control: a constant, a function u(t), a decision vector, or an earlier Solution.
    tol : feasibility tolerance of verify() for success.
    verify_points : dense-grid points per unit of scaled time in verify().
    callback : called with each outer step (an OuterStep; ``step.label`` names the start).
    throw : raise SolveError (carrying the Solution) unless the solve succeeds.
    starts : the start pipeline (``cpet.starts``).  None (default): with time scaling, the
        time-scaled problem from ``guess``, the same on equal intervals, and the time-scaled problem
        warm from the equal-interval solution; the best verified result is returned and every
        start is recorded in ``Solution.starts``; a guess that is a verified-feasible point better than
        every start is continued by the strategy's warm() (``from-guess``); when the best start is
        FEASIBLE because its last NLP solve did not converge, the ``polish`` start continues from it
        with IPOPT and the exact Hessian.
        "single": one start from ``guess``, no polish.  An integer
        N: the default plus N random starts.  Or a ``cpet.starts.Starts``.
    client : a ``distributed.Client`` on which the random starts run.
    inner_check : how the outer loop judges its steps (``cpet.screen``).  "screened" (default): a step
        that a sparse subset of verify()'s dense points already shows violated is rejected on it;
        every other step, and the returned Solution, gets verify()'s full certificate.  "full":
        verify() in full at every step.  Both take the same steps to the same Solution as long as the
        screen finds the dense grid's maxima (it runs on verify()'s own re-simulation; it did on every
        example of ``benchmarks/inner_check.py``); a maximum it misses can only lower a rejected
        step's recorded violation, never accept a step.
    formulation : how the ODE enters each NLP (``cpet.shooting``).  "single-shooting": one sweep from
        x0; "multiple-shooting": the interval-boundary states are decisions too, with continuity rows
        (block-sparse derivatives); "auto" (default): multiple shooting for the pointwise strategy on
        IPOPT when ``grid`` has equal intervals, and for an equal-interval NLP whose single-shooting
        sweep is NaN or inf at its start; single shooting otherwise (``cpet.shooting.formulated``).
        The Solution and its certificate are the same either way.
    """
    from .starts import solve_starts, starts_from

    _check_inputs(problem, grid, tol, verify_points, callback)
    _check_inner_check(inner_check)
    grid = ControlGrid() if grid is None else grid
    strat, plan = strategy_from(strategy, problem), starts_from(starts)
    backend_ = formulated(backend(nlp), formulation, strat, grid)
    _check_size(problem, grid, strat, backend_)
    kw = dict(tol=tol, verify_points=verify_points, callback=callback, inner_check=inner_check)
    with interrupts.guard():
        sol = solve_starts(problem, grid, strat, backend_, plan, guess, kw, client)
    if throw and not sol.success:
        raise SolveError(f"{problem.name}: {sol.status.value} ({sol.message})", sol)
    return sol


def _check_size(problem, grid, strat, backend_) -> None:
    """The NLP's size against the backend's limit, before anything is compiled (the constraint
    count is a lower bound here: the terminal targets; the backend checks the exact one again)."""
    layout = grid.layout(problem, strat.n_extra)
    backend_.check_size(layout.n, len(problem.terminal))


def _check_inputs(problem, grid, tol, verify_points, callback) -> None:
    if not isinstance(problem, Problem):
        raise ProblemError(f"problem: expected a cpet Problem, got {type(problem).__name__}.")
    if grid is not None and not isinstance(grid, ControlGrid):
        raise OptionsError(f"grid: expected a ControlGrid, got {type(grid).__name__}.")
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.integer, np.floating)) or not (np.isfinite(tol) and tol > 0):
        raise OptionsError(f"tol: got {tol!r}; give a positive feasibility tolerance such as 1e-6.")
    if isinstance(verify_points, bool) or not isinstance(verify_points, (int, np.integer)) or verify_points < 1:
        raise OptionsError(f"verify_points: got {verify_points!r}; give an integer ≥ 1 (dense-grid points per unit "
                           "of scaled time, default 10000).")
    if callback is not None and not callable(callback):
        raise OptionsError(f"callback: got {type(callback).__name__}; give a function of one OuterStep, or None.")


def _check_inner_check(inner_check) -> None:
    from .screen import INNER_CHECKS

    if not isinstance(inner_check, str) or inner_check not in INNER_CHECKS:
        raise OptionsError(f"inner_check: got {inner_check!r}; give 'screened' (the full verify() only where it "
                           "decides, the default) or 'full' (the full verify() at every outer step).")


def solve_once(problem: Problem, grid: ControlGrid, strat: Strategy, backend_, *, guess=None, tol: float = 1e-6,
               verify_points: int = 10_000, callback=None, label: str = "", inner_check: str = "screened") -> Solution:
    """One start: compile, run the strategy from ``guess``, verify, assemble the Solution."""
    layout = grid.layout(problem, strat.n_extra)
    t0 = time.perf_counter()
    try:
        evaluator = Evaluator(strat.functionals(layout))
    except Exception:
        interrupts.check()                 # a Ctrl-C during the build that CasADi turned into another error
        raise
    build = time.perf_counter() - t0
    elo, ehi, eguess = strat.extra_bounds()
    lbz, ubz = layout.bounds()
    lbz[layout.slices["extra"]], ubz[layout.slices["extra"]] = elo, ehi
    z0 = initial_z(layout, guess, extra=eguess)
    judge = _judge(problem, layout, verify_points, tol, inner_check)
    ctx = SolveContext(problem, layout, evaluator, backend_, z0, lbz, ubz, tol, judge, layout.typical(), callback, label)
    outcome, seconds = run_strategy(strat, ctx)
    return assemble(ctx, strat, backend_, outcome, Timing(build=build, solve=seconds))


def _judge(problem, layout, verify_points: int, tol: float, inner_check: str):
    """The judge of the outer loop's steps: verify() in full, or screened (``cpet.screen``)."""
    _check_inner_check(inner_check)
    if inner_check == "screened":
        from .screen import ScreenedJudge

        return ScreenedJudge(problem, layout, points_per_unit=verify_points, tol=tol)
    return lambda z: _verify(problem, layout, z, points_per_unit=verify_points, tol=tol)


def run_strategy(strat: Strategy, ctx: SolveContext) -> tuple[Outcome, float]:
    """``strat.run(ctx)`` and its seconds; an interrupt returns the last verified iterate (or the start)."""
    t1 = time.perf_counter()
    try:
        with interrupts.surfaced():
            outcome = strat.run(ctx)
    except KeyboardInterrupt:
        outcome = interrupted_outcome(ctx)
    return outcome, time.perf_counter() - t1


def interrupted_outcome(ctx: SolveContext) -> Outcome:
    """The Outcome of a Ctrl-C: the last verified iterate the strategy kept, else the start."""
    if ctx.best is not None:
        z, w, _ = ctx.best
        kept = "the last verified iterate is kept"
    elif ctx.partial is not None:
        z, w = ctx.partial
        kept = "no iterate was verified: the NLP's last iterate is kept, not verified"
    else:
        z, w = ctx.z0, np.zeros(ctx.evaluator.fs.n_w)
        kept = "no iterate was verified: the start is kept"
    return Outcome(z, w, Status.INTERRUPTED, f"interrupted by the user; {kept}")


def assemble(ctx: SolveContext, strat: Strategy, backend_, outcome: Outcome, timing: Timing) -> Solution:
    """The frozen record: trajectory, costate and the final verify() report."""
    layout, pb, ev = ctx.layout, ctx.problem, ctx.evaluator
    t_start = time.perf_counter()
    outcome, ver = _final_verification(ctx, outcome)
    z, w = np.asarray(outcome.z, dtype=float), np.asarray(outcome.w, dtype=float)
    t, x, _ = ev.trajectory(z, w)
    costate = ev.costate(z, w)
    F = ev.values(z, w)
    u = layout.control_at(z, t).T
    timing = Timing(timing.build, timing.solve, ctx.verify_seconds, time.perf_counter() - t_start)
    names = Names(pb.states, pb.controls, pb.params, [g.name for g in pb.path], ev.fs.output_names)
    return Solution(
        status=outcome.status, message=outcome.message,
        cost=float(ver.cost if np.isfinite(ver.cost) else F[0]),
        z=z, sigma=layout.sigma_matrix(z), theta=layout.theta(z), switching_times=layout.switching_times(z),
        params=z[layout.slices["params"]], t=t, x=x, u=u, costate=costate, verification=ver,
        outer=ctx.steps, nit=ctx.nit, nfev=ev.nfev, njev=ev.njev, timing=timing, names=names,
        strategy=strat.name, strategy_settings=_plain(strat.settings()), strategy_report=outcome.report,
        nlp=backend_.name, grid=layout.grid, w=w, functionals=F, n_extra=layout.slices["extra"].stop - layout.n_core,
        problem_name=pb.name, problem=pb,
    )


def _final_verification(ctx: SolveContext, outcome: Outcome) -> tuple[Outcome, Verification]:
    """verify() of the final z; after an interrupt — before or during this verify() — the kept
    iterate's own record instead (no new re-simulation: a Ctrl-C ends the run at once)."""

    if outcome.status is not Status.INTERRUPTED:
        try:
            with interrupts.surfaced():
                return outcome, ctx.certify(np.asarray(outcome.z, dtype=float))
        except KeyboardInterrupt:
            outcome = interrupted_outcome(ctx)
    if ctx.best is not None and ctx.best[2] is not None and np.array_equal(ctx.best[0], outcome.z):
        return outcome, ctx.best[2]
    return outcome, Verification.failed("not verified: the solve was interrupted before a verified iterate was kept")


def _plain(d: dict) -> dict:
    return {k: (v if isinstance(v, (int, float, str, bool, type(None))) else repr(v)) for k, v in d.items()}
