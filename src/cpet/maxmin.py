"""Maxmin optimal control, thesis Chapter 3 (Problem P3).

Maximize the violation-avoidance parameter

    δ = min_{0≤t≤T} min_i g_i(x(t))                                    (3.5)

over the controls, subject to the system, its terminal conditions, the
time-scaling constraint (3.10) and the problem's own hard constraints (a time
budget as the bounds of a free horizon, terminal equalities, path and
canonical constraints of the ``Problem``).  Chapter 3's sign: a clearance
g_i ≥ δ.

Two independent methods:

* :func:`bisection` — the thesis' method.  For a fixed δ the auxiliary problem
  P3δ(p) (3.16) minimizes Σ_i ∫_0^1 L_{i,ε}(g_i − δ) ds with the smoothing
  (3.15); δ and ε are inputs ``w`` of one compiled graph (no rebuild per δ).
  The violation-avoidance function Ψ(δ) (3.62)-(3.63) is evaluated from its
  solution by the dense-grid re-simulation of verify(), and Algorithm 3.1
  brackets (δ2 ← δ2 + c0 until Ψ(δ2) > 0) and bisects (3.64) for the largest
  root.  Each outer step is recorded in ``Solution.outer``.
* :func:`epigraph` — δ is a system parameter, maximize δ subject to
  δ − g_i(x(t)) ≤ 0 for all t, solved by an ordinary strategy (ExactPenalty,
  Algorithm 5.1, by default).

Both return a Solution whose ``cost`` is δ, whose ``extra["maxmin"]`` holds
the achieved clearances, and whose ``max_violation`` counts the clearances
against the reported δ as well as the hard constraints.
"""

from __future__ import annotations

import inspect
import logging
from dataclasses import dataclass, replace
from typing import Callable, Sequence

import numpy as np

from .errors import ProblemError
from .grid import ControlGrid
from .problem import Canonical, PathConstraint, Problem
from .solution import Status
from .strategies.base import Strategy, base_functionals
from .strategies.defect import correct_terminal_targets
from .strategies.smoothing import smoothed

__all__ = ["Clearance", "MaxMin", "ViolationAvoidance", "bisection", "resume_bisection", "resume_if_beaten", "epigraph",
           "clearance_report"]

log = logging.getLogger(__name__)
PREFIX = "clearance"


@dataclass(frozen=True)
class Clearance:
    """A clearance g(t, x, u, p); the maxmin maximizes δ with g ≥ δ for all t, (3.6)."""

    name: str
    fun: Callable


@dataclass(frozen=True)
class MaxMin:
    """Problem P3: a Problem without cost (the hard part) and its clearances.

    Parameters
    ----------
    problem : the system, x0, horizon (a free horizon's upper bound is a time
        budget), bounds, terminal equalities and any hard path or canonical
        constraints.  Its cost must be empty: δ is the objective.
    clearances : the g_i of (3.3); at least one, unique names.
    delta_bounds : bounds of δ as a decision variable (epigraph form).
    """

    problem: Problem
    clearances: Sequence[Clearance]
    delta_bounds: tuple = (-1e6, 1e6)

    def __post_init__(self):
        if not isinstance(self.problem, Problem):
            raise ProblemError(f"MaxMin.problem: expected a cpet Problem, got {type(self.problem).__name__}.")
        if self.problem.terminal_cost is not None or self.problem.running_cost is not None:
            raise ProblemError("MaxMin.problem: has a cost; a maxmin maximizes δ, so build the Problem "
                               "without terminal_cost and running_cost.")
        cl = (self.clearances,) if isinstance(self.clearances, Clearance) else tuple(self.clearances)
        if not cl or not all(isinstance(c, Clearance) for c in cl):
            raise ProblemError("MaxMin.clearances: give one or more Clearance(name, g) objects (g ≥ δ for all t).")
        if len({c.name for c in cl}) != len(cl):
            raise ProblemError("MaxMin.clearances: names must be unique.")
        lo, hi = (float(v) for v in self.delta_bounds)
        if not lo < hi:
            raise ProblemError(f"MaxMin.delta_bounds: got ({lo}, {hi}); need lower < upper.")
        object.__setattr__(self, "clearances", cl)
        object.__setattr__(self, "delta_bounds", (lo, hi))
        self.auxiliary()   # validates the clearance functions on floats and symbols

    @property
    def names(self) -> list[str]:
        return [f"{PREFIX}[{c.name}]" for c in self.clearances]

    def auxiliary(self) -> Problem:
        """The Problem the bisection solves: hard constraints plus −g_i ≤ 0 (no collision) for verify()."""
        pb = self.problem
        extra = [PathConstraint(n, _negated(c.fun)) for n, c in zip(self.names, self.clearances)]
        return pb.with_(path=(*pb.path, *extra), name=f"{pb.name}:aux")

    def epigraph_problem(self, delta_guess: float) -> Problem:
        """δ appended as the last system parameter; minimize −δ/s s.t. δ − g_i ≤ 0 (the epigraph form).

        s = max(|delta_guess|, 1) puts the objective at order one, as the penalty weights of the
        continuation strategies assume.  Measured on abort-landing-rate (δ ≈ 500 ft): with s = 1 the
        warm ExactPenalty traded 0.18 of violation for 38 ft of δ and ended infeasible.
        """
        pb, (lo, hi) = self.problem, self.delta_bounds
        scale = max(abs(float(delta_guess)), 1.0)
        if not lo <= delta_guess <= hi:
            raise ProblemError(f"delta_guess: {delta_guess} lies outside delta_bounds ({lo}, {hi}).")
        cut = lambda fn: None if fn is None else _drop_last(fn)  # noqa: E731
        plo, phi = pb.param_bounds
        return Problem(
            states=pb.states, controls=pb.controls, dynamics=cut(pb.dynamics), x0=pb.x0, T=pb.T,
            control_bounds=pb.control_bounds, params=(*pb.params, "delta"),
            param_bounds=(np.append(plo, lo), np.append(phi, hi)), param_guess=np.append(pb.param_guess, delta_guess),
            terminal_cost=lambda T, x, p: -p[-1] / scale, terminal=pb.terminal, T_guess=pb.T_guess,
            canonical=[Canonical(c.name, cut(c.terminal), cut(c.running), c.kind) for c in pb.canonical],
            path=[*(PathConstraint(g.name, cut(g.fun)) for g in pb.path),
                  *(PathConstraint(n, _shortfall(c.fun)) for n, c in zip(self.names, self.clearances))],
            name=f"{pb.name}:epigraph",
        )


def _negated(fn):
    return lambda t, x, u, p: -fn(t, x, u, p)


def _drop_last(fn):
    return lambda a, x, *rest: fn(a, x, *rest[:-1], rest[-1][:-1])


def _shortfall(fn):
    return lambda t, x, u, p: p[-1] - fn(t, x, u, p[:-1])


class ViolationAvoidance(Strategy):
    """Algorithm 3.1: bracketing and bisection on Ψ(δ), one auxiliary problem (3.16) per step.

    Parameters
    ----------
    delta1 : δ1, a value known attainable (Ψ(δ1) = 0 is checked first).   delta2 : first trial δ2.
    c0 : bracketing step, δ2 ← δ2 + c0 while Ψ(δ2) = 0 (Remark 3.5).
    rtol, atol : stop when δ2 − δ1 < rtol·|δ1| + atol (the ϵ of Step 3).
    eps0, eps_factor, eps_min : smoothing ε of (3.15) for each auxiliary problem,
        ε = clip(eps_factor·(δ2 − δ1), eps_min, eps0).  **Choice**: ε shrinks with the
        bracket; a fixed ε biases the root low by up to about ε (near the root the
        minimizer of ∫L_ε may trade a slight violation for a shorter contact).
    eps_shrink : if > 0, a trial with Ψ(δ) > 0 is solved again with ε ← eps_shrink·ε (down to
        eps_min, continuing from the last solution) while each retry at least halves Ψ.  Off by
        default.  With ε larger than the margin δ* − δ, L_ε(δ − g) cannot vanish and the minimizer
        of (3.16) may trade a slight violation for a shorter contact (a false "not attained" that
        caps every later δ).  Measured on robot-one-obstacle, p = 80, min-time start: it did not
        help there (Ψ(0.4) = 3.168e-2 at ε = 0.05, 3.166e-2 at ε = 0.005: a local minimum of
        (3.16), not the smoothing bias) and cost 3 more solves.
    psi_tol : Ψ(δ) ≤ psi_tol counts as Ψ(δ) = 0 (Ψ is a dense-grid maximum in floating point).
    hard_eps, hard_gamma : transcription ∫ L_ε(g) ds ≤ γ of the problem's own path constraints.
    max_steps : budget of auxiliary solves.
    measure : "s" integrates (3.16) in scaled time as the thesis does; "t" in real time.

    Hard constraints (terminal, horizon, path, canonical) are constraints of every
    auxiliary problem; an auxiliary solution that violates them counts as Ψ(δ) > 0
    (δ not attained from this start).  **Choice**: each auxiliary solve is warm-started
    from the solution at δ1, the largest δ found attainable so far.
    """

    name = "violation-avoidance"

    def __init__(self, delta1=0.0, delta2=None, c0=None, rtol=1e-4, atol=1e-9, eps0=None, eps_factor=0.25,
                 eps_min=None, psi_tol=1e-7, hard_eps=1e-4, hard_gamma=1e-7, max_steps=60, measure="s", eps_shrink=0.0):
        self.delta1 = float(delta1)
        self.delta2 = float(self.delta1 + 1.0 if delta2 is None else delta2)
        if not self.delta2 > self.delta1:
            raise ProblemError(f"ViolationAvoidance.delta2: got {self.delta2}; it must exceed delta1 = {self.delta1}.")
        self.c0 = float(self.delta2 - self.delta1 if c0 is None else c0)
        if not self.c0 > 0:
            raise ProblemError(f"ViolationAvoidance.c0: got {self.c0}; the bracketing step must be > 0.")
        self.rtol, self.atol, self.eps_factor, self.psi_tol = float(rtol), float(atol), float(eps_factor), float(psi_tol)
        self.eps0 = float(0.25 * self.c0 if eps0 is None else eps0)
        self.eps_min = float(0.1 * self.rtol * max(abs(self.delta2), 1e-3) if eps_min is None else eps_min)
        self.hard_eps, self.hard_gamma, self.max_steps = float(hard_eps), float(hard_gamma), int(max_steps)
        if measure not in ("s", "t"):
            raise ProblemError(f"ViolationAvoidance.measure: got {measure!r}; use 's' (∫ ds, (3.16)) or 't' (∫ dt).")
        self.measure = measure
        self.eps_shrink = float(eps_shrink)
        if not 0.0 <= self.eps_shrink < 1.0:
            raise ProblemError(f"ViolationAvoidance.eps_shrink: got {eps_shrink}; give a factor in [0, 1) (0 disables).")

    def functionals(self, layout):
        pb = layout.problem
        clear = [i for i, g in enumerate(pb.path) if g.name.startswith(PREFIX + "[")]
        hard = [i for i in range(len(pb.path)) if i not in clear]
        fs, _ = base_functionals(layout, n_w=2 + len(hard), w_names=("delta", "eps", *[f"gamma[{pb.path[i].name}]" for i in hard]))
        exprs = fs.path_exprs()
        delta, eps = fs.w[0], fs.w[1]
        objective = 0
        for i in clear:       # exprs[i] = −g_i, so δ − g_i = δ + exprs[i]; L_ε of (3.15)
            objective = objective + fs.integral(smoothed(delta + exprs[i], eps), f"L_eps[{pb.path[i].name}]", measure=self.measure)
        for j, i in enumerate(hard):
            q = fs.integral(smoothed(exprs[i], self.hard_eps), f"L_eps[{pb.path[i].name}]", measure="s")
            fs.add(f"transcribed[{pb.path[i].name}]", q - fs.w[2 + j], -np.inf, 0.0)
        fs.set_objective(objective)
        self._clear, self._hard, self._problem = [pb.path[i].name for i in clear], len(hard), pb
        return fs

    # -- Ψ(δ), (3.62)-(3.63) ------------------------------------------------------
    def psi(self, ver: dict, delta: float) -> tuple[float, float]:
        """(Ψ(δ), hard violation) of one re-simulated auxiliary solution."""
        if not ver.get("ok", True):
            return np.inf, np.inf
        return float(max(0.0, delta - self.achieved(ver))), hard_violation(ver, self._clear, self._problem)

    def achieved(self, ver: dict) -> float:
        """min_i min_t g_i of one re-simulated auxiliary solution (dense grid); −inf if it failed."""
        if not ver.get("ok", True):
            return -np.inf
        return float(min(-ver["constraints"][n]["max"] for n in self._clear))

    def _eps(self, lo, hi):
        return float(np.clip(self.eps_factor * (hi - lo), self.eps_min, self.eps0)) if np.isfinite(hi) else self.eps0

    def _step(self, run, delta, lo, hi, z_start, phase, eps=None):
        eps = self._eps(lo, hi) if eps is None else float(eps)
        w = np.concatenate([[delta, eps], np.full(self._hard, self.hard_gamma)])
        res = run.solve_nlp(w, z_start)
        ver = run.verify(res.z)
        psi, hard = self.psi(ver, delta)
        for _ in range(3):          # SLSQP may stop with the hard constraints met only to ~1e-4: resume
            if hard <= run.tol or res.status in ("interrupted", "numerical"):
                break
            correct_terminal_targets(run, res.z, w, ver)
            more = run.solve_nlp(w, res.z)
            more.nit += res.nit
            res, ver = more, run.verify(more.z)
            psi, hard = self.psi(ver, delta)
        attained = psi <= self.psi_tol and hard <= run.tol
        run.record(delta=float(delta), psi=psi, eps=eps, cost=float(res.f), objective=float(res.f), hard_violation=hard,
                   violation=max(psi, hard), nit=res.nit, nlp_status=res.status, phase=phase, attained=bool(attained),
                   min_clearance=self.achieved(ver))
        if res.status == "interrupted":
            raise KeyboardInterrupt
        return attained, res, w

    def _trial(self, run, delta, lo, hi, best, last, phase):
        """Ψ at δ from the δ1 solution; if not attained, once more from the last iterate, then
        with smaller ε (``eps_shrink``) from the better of the two."""
        ok, res, w = self._step(run, delta, lo, hi, best[0], phase)
        row = run.rows[-1]
        if not ok and last is not None and not np.array_equal(last, best[0]):
            ok2, res2, w2 = self._step(run, delta, lo, hi, last, phase + "-retry")
            if ok2 or run.rows[-1]["violation"] < row["violation"]:
                ok, res, w, row = ok2, res2, w2, run.rows[-1]
        eps = row["eps"]
        while not ok and self.eps_shrink > 0 and eps > self.eps_min and len(run.rows) < self.max_steps:
            eps = max(self.eps_shrink * eps, self.eps_min)
            ok2, res2, w2 = self._step(run, delta, lo, hi, res.z, phase + "-eps", eps=eps)
            new = run.rows[-1]
            better = ok2 or new["violation"] < row["violation"]
            if better:
                ok, res, w, old_psi, row = ok2, res2, w2, row["psi"], new
            if not ok and (not better or new["psi"] > 0.5 * old_psi):
                break                                   # no progress: δ looks beyond reach
        witness = row["min_clearance"] if row["hard_violation"] <= run.tol else -np.inf
        return ok, res, w, witness

    def run(self, run):
        """Algorithm 3.1.  **Choices**: a trial's solution whose min g_i (dense grid) lies above δ1
        raises δ1 to that value, attained or not (the solution witnesses it; an attained
        auxiliary solution of (3.16) has g_i ≥ δ + ε where L_ε vanishes); if that lifts δ1 to or
        above δ2, the earlier Ψ(δ2) > 0 was a false "not attained" (a local minimum of (3.16) or
        the hard constraints missed) and bracketing resumes from δ1.  A failed trial is retried
        once from the last iterate before it counts as Ψ(δ) > 0."""
        lo, hi = self.delta1, np.inf
        ok, res, w = self._step(run, lo, lo, hi, run.z0, "start")
        if not ok:
            row = run.rows[-1]
            return res.z, w, Status.INFEASIBLE, (f"δ1 = {lo:g} is not attained from this start (Ψ = {row['psi']:.3g}, "
                                                 f"hard violation {row['hard_violation']:.3g}); lower delta1 or change the guess")
        best = run.best = (res.z, np.concatenate([[lo], w[1:]]))
        trial, last = self.delta2, res.z
        while True:
            bracketing = not np.isfinite(hi)
            if bracketing:
                delta = trial
            elif hi - lo < self.rtol * abs(lo) + self.atol:
                break
            else:
                delta = 0.5 * (lo + hi)                      # Steps 3-4, (3.64)
            if len(run.rows) >= self.max_steps:
                break
            ok, res, w, witness = self._trial(run, delta, lo, hi, best, last, "bracket" if bracketing else "bisect")
            last = res.z
            if ok:
                lo, best = delta, (res.z, w)
            else:
                hi = delta
            if witness - self.psi_tol > lo:
                lo = witness - self.psi_tol
                best = (res.z, np.concatenate([[lo], w[1:]]))
            if lo >= hi:                                   # the failed δ2 is witnessed: resume bracketing
                hi = np.inf
            run.best = best
            trial = lo + self.c0 if ok or not np.isfinite(hi) else trial   # Step 2: δ2 + c0 while Ψ(δ2) = 0
        self.bracket = (lo, hi)
        if not np.isfinite(hi) or hi - lo >= self.rtol * abs(lo) + self.atol:
            return best[0], best[1], Status.MAX_ITER, f"step budget {self.max_steps} used; δ ∈ [{lo:.6g}, {hi:.6g}]"
        return best[0], best[1], Status.SUCCESS, f"largest root of Ψ in [{lo:.8g}, {hi:.8g}] after {len(run.rows)} steps"


def hard_violation(ver: dict, clearance_names, problem=None) -> float:
    """Largest violation of everything but the clearances: terminal, horizon, path, canonical."""
    items = [abs(e) for e in ver.get("terminal_errors", {}).values()] + [ver.get("horizon_violation", 0.0)]
    items += [max(c["max"], 0.0) for n, c in ver.get("constraints", {}).items() if n not in clearance_names]
    kinds = {c.name: c.kind for c in problem.canonical} if problem is not None else {}
    items += [abs(v) if kinds.get(n) == "eq" else max(v, 0.0) for n, v in ver.get("canonical", {}).items()]
    return float(max(items, default=0.0))


def clearance_report(mm: MaxMin, sol, delta: float) -> dict:
    """Min clearance per g_i (dense grid), and the violation of everything against the reported δ."""
    ver = sol.verification
    if not ver.get("ok", True):
        return {"delta": float(delta), "min_clearance": {}, "max_violation": float("inf")}
    mins = {}
    for c, n in zip(mm.clearances, mm.names):
        entry = ver["constraints"][n]                 # aux: max(−g); epigraph: max(δ − g)
        value = -entry["max"] if sol.problem_name.endswith(":aux") else sol.params[-1] - entry["max"]
        mins[c.name] = {"min": float(value), "t": float(entry["t"])}
    hard = hard_violation(ver, mm.names, mm.problem)
    shortfall = max(max(delta - m["min"] for m in mins.values()), 0.0)
    return {"delta": float(delta), "min_clearance": mins, "clearance_violation": float(shortfall),
            "hard_violation": hard, "max_violation": float(max(hard, shortfall))}


def _finish(mm, sol, delta, method, more=None):
    rep = clearance_report(mm, sol, delta)
    ver = {**sol.verification, "max_violation": rep["max_violation"], "maxmin": rep}
    return replace(sol, cost=float(delta), verification=ver, extra={**sol.extra, "maxmin": {"method": method, **rep, **(more or {})}})


def bisection(mm: MaxMin, grid: ControlGrid | None = None, strategy: ViolationAvoidance | None = None, nlp="slsqp", *,
              guess=None, **kw):
    """Maximize δ by Algorithm 3.1 (bracketing and bisection on Ψ, (3.62)-(3.64)).

    ``guess`` is the start of the first auxiliary problem (constant, u(t), Solution or
    decision vector of the auxiliary layout); ``kw`` go to ``solve`` (tol, callback, ...).
    Returns a Solution with ``cost`` = δ1 (the largest δ found attained), the control at δ1.
    """
    from .solve import solve

    if not isinstance(mm, MaxMin):
        raise ProblemError(f"bisection: expected a MaxMin, got {type(mm).__name__}.")
    strategy = ViolationAvoidance() if strategy is None else strategy
    if not isinstance(strategy, ViolationAvoidance):
        raise ProblemError("bisection: strategy must be a ViolationAvoidance (Algorithm 3.1).")
    sol = solve(mm.auxiliary(), grid, strategy, nlp, guess=guess, **kw)
    lo, hi = getattr(strategy, "bracket", (strategy.delta1, np.inf))
    delta = float(sol.extra["w"][0]) if sol.extra["w"].size else lo
    return _finish(mm, sol, delta, "bisection", {"bracket": [float(lo), float(hi)], "steps": len(sol.outer)})


def resume_bisection(mm: MaxMin, grid: ControlGrid, sol, strategy: ViolationAvoidance, nlp="slsqp", **kw):
    """Algorithm 3.1 once more, started at a verified solution ``sol`` of either method.

    δ1 just below sol's smallest clearance (its Ψ(δ1) = 0 is re-checked by the first auxiliary solve), then bracketing
    upward with the strategy's c0.  Used when the epigraph form, warm-started from the
    bisection's control, verifies a larger δ than the bisection reached: Algorithm 3.1's
    answer depends on the path of its auxiliary solves (a trial marked unattained caps every
    later δ), and the epigraph's control is a start from which it can be re-run.
    ``grid`` must have the same p as ``sol`` (the control part of the decision vector is reused).
    """
    n_core = grid.layout(mm.auxiliary()).n_core
    achieved = min(m["min"] for m in sol.extra["maxmin"]["min_clearance"].values())   # dense grid
    delta1 = achieved - 10 * strategy.rtol * abs(achieved) - strategy.atol
    own = inspect.signature(ViolationAvoidance).parameters
    # ε no larger than the start's margin over δ1: L_ε(δ1 − g) then vanishes at the start, and the first
    # auxiliary solve does not trade clearance away (with the bracketing ε0 it lost 0.0055 on robot p = 20)
    eps0 = max(min(strategy.eps0, achieved - delta1), strategy.eps_min)
    settings = {k: v for k, v in strategy.settings().items() if k in own} | {
        "delta1": delta1, "delta2": delta1 + strategy.c0, "eps0": eps0}
    return bisection(mm, grid, ViolationAvoidance(**settings), nlp, guess=np.asarray(sol.z)[:n_core], **kw)


def resume_if_beaten(mm: MaxMin, grid: ControlGrid, b, w, strategy: ViolationAvoidance, nlp="slsqp", **kw):
    """(bisection Solution to report, record fields): ``b``, or the bisection resumed from the
    epigraph Solution ``w`` when ``w`` verified a δ above ``b``'s by more than the bisection's rtol
    and the resumed bisection succeeds higher.  The record keeps ``b``'s δ as ``bisection_starts``."""
    fields = {"bisection_starts": float(b.cost), "bisection_resumed": None, "bisection_resumed_status": None}
    if not (w.success and w.cost > b.cost + strategy.rtol * abs(b.cost)):
        return b, fields
    r = resume_bisection(mm, grid, w, strategy, nlp, **kw)
    fields.update(bisection_resumed=float(r.cost), bisection_resumed_status=r.status.name)
    return (r if r.success and r.cost > b.cost else b), fields


def epigraph(mm: MaxMin, grid: ControlGrid | None = None, strategy=None, nlp="slsqp", *, guess=None,
             delta_guess: float | None = None, **kw):
    """Maximize δ in epigraph form: δ a system parameter, δ − g_i(x(t)) ≤ 0 for all t.

    ``strategy`` defaults to ExactPenalty (Algorithm 5.1).  ``delta_guess`` defaults to the
    smallest clearance along the initial guess (a feasible start for the clearances).
    """
    from .solve import solve
    from .strategies import ExactPenalty

    if not isinstance(mm, MaxMin):
        raise ProblemError(f"epigraph: expected a MaxMin, got {type(mm).__name__}.")
    grid = ControlGrid() if grid is None else grid
    if delta_guess is None:
        delta_guess = initial_clearance(mm, grid, guess)
    lo, hi = mm.delta_bounds
    problem = mm.epigraph_problem(float(np.clip(delta_guess, lo, hi)))
    z_guess = guess
    if isinstance(guess, np.ndarray) and guess.ndim == 1:     # a decision vector of the auxiliary layout: append δ
        z_guess = _with_delta(mm, grid, guess, delta_guess)
    sol = solve(problem, grid, ExactPenalty() if strategy is None else strategy, nlp, guess=z_guess, **kw)
    return _finish(mm, sol, float(sol.params[-1]), "epigraph")


def initial_clearance(mm: MaxMin, grid: ControlGrid, guess) -> float:
    """min_i min_t g_i along the trajectory of the initial guess (dense-grid re-simulation)."""
    from .verify import verify

    aux = mm.auxiliary()
    layout = grid.layout(aux)
    ver = verify(aux, layout, layout.initial_guess(guess), points_per_unit=2000)
    if not ver.get("ok", True):
        raise ProblemError("guess: the initial guess cannot be simulated; give another guess or delta_guess.")
    return float(min(-ver["constraints"][n]["max"] for n in mm.names))


def _with_delta(mm, grid, z, delta):
    layout = grid.layout(mm.auxiliary())
    core = np.asarray(z, dtype=float)[: layout.n_core]
    if core.size != layout.n_core:
        raise ProblemError(f"guess: a decision vector of length {layout.n_core} is expected, got {np.size(z)}.")
    return np.concatenate([core, [delta]])
