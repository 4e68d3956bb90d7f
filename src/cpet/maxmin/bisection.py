"""Algorithm 3.1: bracketing and bisection on the violation-avoidance function Ψ(δ).

For a fixed δ the auxiliary problem P3δ(p) (3.16) minimizes Σ_i ∫_0^1 L_{i,ε}(δ − g_i) ds
with the smoothing (3.15); δ and ε are inputs ``w`` of one compiled graph (no rebuild
per δ).  Ψ(δ) (3.62)-(3.63) is evaluated from its solution by the dense-grid
re-simulation of verify(), and Algorithm 3.1 brackets (δ2 ← δ2 + c0 until Ψ(δ2) > 0)
and bisects (3.64) for the largest root.  Whether a trial's δ counts as attained is decided by
the option ``attainability`` (``attainability.py``): Ψ(δ) = 0 on the dense grid (the default),
or the tests of Theorem 3.1 (3.17) or Theorem 3.2 (3.22)-(3.23).  Each trial is an outer step with
the numbers ``delta``, ``psi``, ``eps``, ``hard_violation``, ``phase``, ``attained``,
``min_clearance``, and under a theorem's test also ``J``, ``J_error``, ``M``, ``J_limit`` and
``shortfall_bound`` (``attainability.Quantities``, ``shortfall_bound``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import OptionsError, ProblemError
from ..grid import ControlGrid
from ..nlp.base import NLPStatus
from ..records import OuterStep
from ..simulate import SimulationBudget, SimulationFailed
from ..solution import Status
from ..strategies.base import Outcome, Strategy
from ..strategies.defect import corrected_targets
from ..strategies.direct import base_functionals
from ..strategies.smoothing import smoothed
from ..verify import path_samples
from . import attainability as A
from .problem import MaxMin, clearance_indices
from .report import finish, hard_violation

__all__ = ["ViolationAvoidance", "bisection", "resume_bisection", "resume_if_beaten", "confirm_bisection"]


@dataclass
class _State:
    """Per-solve state of the bisection: which constraints are clearances, the NLP data."""

    clear: list
    n_hard: int
    data: np.ndarray


@dataclass(frozen=True)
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
        default.  Measured on robot-one-obstacle, p = 80, min-time start: it did not help there
        (Ψ(0.4) = 3.168e-2 at ε = 0.05, 3.166e-2 at ε = 0.005: a local minimum of (3.16), not the
        smoothing bias) and cost 3 more solves.
    psi_tol : Ψ(δ) ≤ psi_tol counts as Ψ(δ) = 0 (Ψ is a dense-grid maximum in floating point).
    hard_eps, hard_gamma : transcription ∫ L_ε(g) ds ≤ γ of the problem's own path constraints.
    max_steps : budget of auxiliary solves.
    measure : "s" integrates (3.16) in scaled time as the thesis does; "t" in real time.
    attainability : when a trial's δ counts as attained (its hard constraints met to verify()'s tol):
        "resimulation" — Ψ(δ) ≤ psi_tol on verify()'s dense grid (3.62)-(3.63);
        "theorem-3.1" — the necessary condition (3.17), J_ε(δ) ≤ Nε/4, is not refuted (the step
        records Lemma 3.1's bound on the shortfall such a δ may still have);
        "theorem-3.2" — the sufficient condition (3.22)-(3.23), J_ε(δ) ≤ (ε/8)·min{ε/(4M), 1}.
        J_ε and M are computed from the re-simulated trajectory (``attainability.py``).  The
        min-clearance witness (``run``) belongs to the re-simulation test and is used with it only.

    Hard constraints (terminal, horizon, path, canonical) are constraints of every
    auxiliary problem; an auxiliary solution that violates them counts as Ψ(δ) > 0
    (δ not attained from this start).  **Choice**: each auxiliary solve is warm-started
    from the solution at δ1, the largest δ found attainable so far.  The outcome's report
    holds the proven bracket: ``delta_low`` (attained) and ``delta_high`` (inf when unbounded).
    """

    name = "violation-avoidance"
    delta1: float = 0.0
    delta2: float | None = None
    c0: float | None = None
    rtol: float = 1e-4
    atol: float = 1e-9
    eps0: float | None = None
    eps_factor: float = 0.25
    eps_min: float | None = None
    psi_tol: float = 1e-7
    hard_eps: float = 1e-4
    hard_gamma: float = 1e-7
    max_steps: int = 60
    measure: str = "s"
    eps_shrink: float = 0.0
    attainability: str = "resimulation"

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 - frozen dataclass
        set_("delta1", float(self.delta1))
        set_("delta2", float(self.delta1 + 1.0 if self.delta2 is None else self.delta2))
        if not self.delta2 > self.delta1:
            raise OptionsError(f"ViolationAvoidance.delta2: got {self.delta2}; it must exceed delta1 = {self.delta1}.")
        set_("c0", float(self.delta2 - self.delta1 if self.c0 is None else self.c0))
        if not self.c0 > 0:
            raise OptionsError(f"ViolationAvoidance.c0: got {self.c0}; the bracketing step must be > 0.")
        for k in ("rtol", "atol", "eps_factor", "psi_tol", "hard_eps", "hard_gamma", "eps_shrink"):
            set_(k, float(getattr(self, k)))
        set_("eps0", float(0.25 * self.c0 if self.eps0 is None else self.eps0))
        set_("eps_min", float(0.1 * self.rtol * max(abs(self.delta2), 1e-3) if self.eps_min is None else self.eps_min))
        set_("max_steps", int(self.max_steps))
        if self.measure not in ("s", "t"):
            raise OptionsError(f"ViolationAvoidance.measure: got {self.measure!r}; use 's' (∫ ds, (3.16)) or 't' (∫ dt).")
        if self.attainability not in A.TESTS:
            raise OptionsError(f"ViolationAvoidance.attainability: got {self.attainability!r}; use one of "
                               f"{', '.join(map(repr, A.TESTS))} (Ψ(δ) on the dense grid, (3.17), (3.22)-(3.23)).")
        if not 0.0 <= self.eps_shrink < 1.0:
            raise OptionsError(f"ViolationAvoidance.eps_shrink: got {self.eps_shrink}; give a factor in [0, 1) "
                               "(0 disables).")

    def functionals(self, layout):
        pb = layout.problem
        clear = clearance_indices(pb)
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
        return fs

    def init(self, ctx) -> _State:
        """The per-solve state: which path constraints are clearances, the NLP data."""
        pb = ctx.problem
        clear = clearance_indices(pb)
        return _State([pb.path[i].name for i in clear], len(pb.path) - len(clear), np.array(ctx.data, dtype=float))

    # -- Ψ(δ), (3.62)-(3.63) ------------------------------------------------------
    def psi(self, state: _State, ver, delta: float) -> tuple[float, float]:
        """(Ψ(δ), hard violation) of one re-simulated auxiliary solution."""
        if not ver.ok:
            return np.inf, np.inf
        return float(max(0.0, delta - self.achieved(state, ver))), hard_violation(ver, state.clear)

    @staticmethod
    def achieved(state: _State, ver) -> float:
        """min_i min_t g_i of one re-simulated auxiliary solution (dense grid); −inf if it failed."""
        if not ver.ok:
            return -np.inf
        return float(min(-ver.constraints[n].max for n in state.clear))

    def attainment(self, ctx, state: _State, z, delta: float, eps: float, psi: float, hard: float) -> tuple[bool, dict]:
        """(attained, the test's numbers) of one auxiliary solution by the ``attainability`` test."""
        if self.attainability == "resimulation":
            return bool(psi <= self.psi_tol and hard <= ctx.tol), {}
        nan = float("nan")
        out = {"J": nan, "J_error": nan, "M": nan, "J_limit": nan, "shortfall_bound": nan}
        if not (hard <= ctx.tol and np.isfinite(psi)):
            return False, out
        pb = ctx.problem
        try:
            samples = path_samples(pb, ctx.layout, z)
        except (SimulationFailed, SimulationBudget):
            return False, out
        q = A.quantities(samples, clearance_indices(pb), delta, eps, measure=self.measure, p=ctx.layout.grid.p, sign=-1.0)
        if self.attainability == "theorem-3.1":
            ok, limit = A.necessary_3_17(q), q.n * q.eps / 4.0
        else:
            ok, limit = A.sufficient_3_22(q), A.limit_3_22(q)
        out.update(J=q.J, J_error=q.J_error, M=q.M, J_limit=float(limit), shortfall_bound=A.shortfall_bound(q))
        return bool(ok), out

    @property
    def _verdict(self) -> str:
        return {"resimulation": "attained (verified)", "theorem-3.1": "not refuted by (3.17)",
                "theorem-3.2": "attained (Theorem 3.2)"}[self.attainability]

    @property
    def _rejected(self) -> str:
        return {"resimulation": "was not attained", "theorem-3.1": "was refuted by (3.17)",
                "theorem-3.2": "failed (3.22)"}[self.attainability]

    def _eps(self, lo, hi):
        return float(np.clip(self.eps_factor * (hi - lo), self.eps_min, self.eps0)) if np.isfinite(hi) else self.eps0

    def _step(self, ctx, state, delta, lo, hi, z_start, phase, eps=None):
        eps = self._eps(lo, hi) if eps is None else float(eps)
        w = np.concatenate([[delta, eps], np.full(state.n_hard, self.hard_gamma)])
        res = ctx.solve_nlp(w, z_start, data=state.data)
        ver = ctx.verify(res.z)
        psi, hard = self.psi(state, ver, delta)
        for _ in range(3):          # SLSQP may stop with the hard constraints met only to ~1e-4: resume
            if hard <= ctx.tol or res.status.fatal:
                break
            shifted = corrected_targets(ctx, res.z, w, state.data, ver)
            if shifted is not None:
                state.data = shifted
            more = ctx.solve_nlp(w, res.z, data=state.data)
            res = replace(more, nit=more.nit + res.nit)
            ver = ctx.verify(res.z)
            psi, hard = self.psi(state, ver, delta)
        attained, judged = self.attainment(ctx, state, res.z, delta, eps, psi, hard)
        ctx.record(OuterStep(step=len(ctx.steps) + 1, cost=float(res.f), objective=float(res.f),
                             violation=max(psi, hard), nit=res.nit, nlp_status=res.status,
                             values={"delta": float(delta), "psi": psi, "eps": eps, "hard_violation": hard,
                                     "phase": phase, "attained": bool(attained),
                                     "min_clearance": self.achieved(state, ver), **judged}))
        if res.status is NLPStatus.INTERRUPTED:
            raise KeyboardInterrupt
        return attained, res, w

    def _trial(self, ctx, state, delta, lo, hi, best, last, phase):
        """Ψ at δ from the δ1 solution; if not attained, once more from the last iterate, then
        with smaller ε (``eps_shrink``) from the better of the two."""
        ok, res, w = self._step(ctx, state, delta, lo, hi, best[0], phase)
        row = ctx.steps[-1]
        if not ok and last is not None and not np.array_equal(last, best[0]):
            ok2, res2, w2 = self._step(ctx, state, delta, lo, hi, last, phase + "-retry")
            if ok2 or ctx.steps[-1].violation < row.violation:
                ok, res, w, row = ok2, res2, w2, ctx.steps[-1]
        eps = row.value("eps")
        while not ok and self.eps_shrink > 0 and eps > self.eps_min and len(ctx.steps) < self.max_steps:
            eps = max(self.eps_shrink * eps, self.eps_min)
            ok2, res2, w2 = self._step(ctx, state, delta, lo, hi, res.z, phase + "-eps", eps=eps)
            new = ctx.steps[-1]
            better = ok2 or new.violation < row.violation
            if better:
                ok, res, w, old_psi, row = ok2, res2, w2, row.value("psi"), new
            if not ok and (not better or new.value("psi") > 0.5 * old_psi):
                break                                   # no progress: δ looks beyond reach
        witnessed = self.attainability == "resimulation" and row.value("hard_violation") <= ctx.tol
        witness = row.value("min_clearance") if witnessed else -np.inf
        return ok, res, w, witness

    def run(self, ctx) -> Outcome:
        """Algorithm 3.1.  **Choices**: a trial's solution whose min g_i (dense grid) lies above δ1
        raises δ1 to that value, attained or not (the solution witnesses it; an attained
        auxiliary solution of (3.16) has g_i ≥ δ + ε where L_ε vanishes); if that lifts δ1 to or
        above δ2, the earlier Ψ(δ2) > 0 was a false "not attained" (a local minimum of (3.16) or
        the hard constraints missed) and bracketing resumes from δ1.  A failed trial is retried
        once from the last iterate before it counts as Ψ(δ) > 0."""
        state = self.init(ctx)
        lo, hi = self.delta1, np.inf
        ok, res, w = self._step(ctx, state, lo, lo, hi, ctx.z0, "start")
        if not ok:
            row = ctx.steps[-1]
            return Outcome(res.z, w, Status.INFEASIBLE, (
                f"δ1 = {lo:g} {self._rejected} from this start (Ψ = {row.value('psi'):.3g}, "
                f"hard violation {row.value('hard_violation'):.3g}); lower delta1 or change the guess"),
                {"delta_low": lo, "delta_high": np.inf})
        best = (res.z, np.concatenate([[lo], w[1:]]))
        ctx.keep(*best)
        trial, last = self.delta2, res.z
        while True:
            bracketing = not np.isfinite(hi)
            if bracketing:
                delta = trial
            elif hi - lo < self.rtol * abs(lo) + self.atol:
                break
            else:
                delta = 0.5 * (lo + hi)                      # Steps 3-4, (3.64)
            if len(ctx.steps) >= self.max_steps:
                break
            ok, res, w, witness = self._trial(ctx, state, delta, lo, hi, best, last, "bracket" if bracketing else "bisect")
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
            ctx.keep(*best)
            trial = lo + self.c0 if ok or not np.isfinite(hi) else trial   # Step 2: δ2 + c0 while Ψ(δ2) = 0
        report = {"delta_low": lo, "delta_high": hi}
        if not np.isfinite(hi) or hi - lo >= self.rtol * abs(lo) + self.atol:
            return Outcome(best[0], best[1], Status.MAX_ITER, (
                f"step budget {self.max_steps} used: δ = {lo:.6g} is {self._verdict}; "
                + (f"δ = {hi:.6g} {self._rejected} from this start" if np.isfinite(hi) else "no upper δ was tried out")),
                report)
        return Outcome(best[0], best[1], Status.SUCCESS, (
            f"δ = {lo:.8g} is {self._verdict} and δ = {hi:.8g} {self._rejected} from this start after "
            f"{len(ctx.steps)} steps: the largest {'root of Ψ' if self.attainability == 'resimulation' else 'δ passing the test'} "
            "a local search found, not a proven maximum"), report)


def bisection(mm: MaxMin, grid: ControlGrid | None = None, strategy: ViolationAvoidance | None = None, nlp="slsqp", *,
              guess=None, **kw):
    """Maximize δ by Algorithm 3.1 (bracketing and bisection on Ψ, (3.62)-(3.64)).

    ``guess`` is the start of the first auxiliary problem (constant, u(t), Solution or
    decision vector of the auxiliary layout); ``kw`` go to ``solve`` (tol, callback, ...).
    Returns a Solution with ``cost`` = δ1 (the largest δ found attained), the control at δ1,
    and ``maxmin.bracket`` the proven bracket.  With a theorem's attainability test, a δ1 whose
    re-simulated clearance lies more than verify()'s tol below it (possible under (3.17), which is
    necessary only) makes the status VERIFY_FAILED.
    """
    from ..solve import solve

    if not isinstance(mm, MaxMin):
        raise ProblemError(f"bisection: expected a MaxMin, got {type(mm).__name__}.")
    strategy = ViolationAvoidance() if strategy is None else strategy
    if not isinstance(strategy, ViolationAvoidance):
        raise OptionsError("bisection: strategy must be a ViolationAvoidance (Algorithm 3.1).")
    sol = solve(mm.auxiliary(), grid, strategy, nlp, guess=guess, **{"starts": "single", **kw})
    rep = sol.strategy_report
    lo, hi = rep.get("delta_low", strategy.delta1), rep.get("delta_high", np.inf)
    delta = float(sol.w[0]) if sol.w.size else lo
    out = finish(mm, sol, delta, "bisection", bracket=(float(lo), float(hi)))
    short = out.maxmin.clearance_violation
    if strategy.attainability != "resimulation" and out.success and not short <= out.verification.settings.tol:
        out = replace(out, status=Status.VERIFY_FAILED, message=(
            f"{out.message}; re-simulated, the clearance lies {short:.3g} below δ (tolerance "
            f"{out.verification.settings.tol:g})"))
    return out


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
    achieved = sol.maxmin.achieved   # dense grid
    delta1 = achieved - 10 * strategy.rtol * abs(achieved) - strategy.atol
    # ε no larger than the start's margin over δ1: L_ε(δ1 − g) then vanishes at the start, and the first
    # auxiliary solve does not trade clearance away (with the bracketing ε0 it lost 0.0055 on robot p = 20)
    eps0 = max(min(strategy.eps0, achieved - delta1), strategy.eps_min)
    resumed = replace(strategy, delta1=delta1, delta2=delta1 + strategy.c0, eps0=eps0)
    return bisection(mm, grid, resumed, nlp, guess=np.asarray(sol.z)[:n_core], **kw)


def confirm_bisection(mm: MaxMin, grid: ControlGrid, z, achieved: float, strategy: ViolationAvoidance, nlp="slsqp",
                      **kw):
    """Algorithm 3.1 around a control ``z`` whose re-simulated smallest clearance is ``achieved``.

    The first bracket is narrow: δ1 = achieved − 10·rtol·|achieved| (Ψ(δ1) = 0 is re-checked by the
    first auxiliary solve, warm from z, whose min-clearance witness lifts δ1 to its own clearance),
    δ2 = δ1 + c0 with c0 = 10.5·rtol·|achieved| (just above z's clearance).  When Ψ(δ2) > 0 the
    bracket [δ1, δ2] is already within rtol after a bisection step or two; when δ2 is attained, the
    bracketing goes on upward by c0 as Step 2 of Algorithm 3.1 does, so the answer is never below the
    start's.  ε0 no larger than half the start's margin over δ1: L_ε(δ1 − g) and its gradient then
    vanish along the start, and the first auxiliary solve keeps it (with the whole margin as ε it
    moved the control of robot-one-obstacle, p = 20, from a clearance of 0.5568806 to 0.5568800).
    ``z``: a decision vector of the auxiliary layout of ``grid``.
    """
    n_core = grid.layout(mm.auxiliary()).n_core
    width = strategy.rtol * abs(achieved) + strategy.atol
    delta1 = achieved - 10 * width
    eps0 = max(min(strategy.eps0, 0.5 * (achieved - delta1)), strategy.eps_min)
    narrow = replace(strategy, delta1=delta1, delta2=achieved + 0.5 * width, c0=achieved + 0.5 * width - delta1,
                     eps0=eps0)
    return bisection(mm, grid, narrow, nlp, guess=np.asarray(z, dtype=float)[:n_core], **kw)


def resume_if_beaten(mm: MaxMin, grid: ControlGrid, b, w, strategy: ViolationAvoidance, nlp="slsqp", **kw):
    """(bisection Solution to report, record fields): ``b``, or the bisection resumed from the
    epigraph Solution ``w`` when ``w`` verified a δ above ``b``'s by more than the bisection's rtol
    and the resumed bisection succeeds higher (or was interrupted: the caller reports the Ctrl-C).  The record keeps ``b``'s δ as ``bisection_starts``."""
    fields_ = {"bisection_starts": float(b.cost), "bisection_resumed": None, "bisection_resumed_status": None}
    if not (w.success and w.cost > b.cost + strategy.rtol * abs(b.cost)):
        return b, fields_
    r = resume_bisection(mm, grid, w, strategy, nlp, **kw)
    fields_.update(bisection_resumed=float(r.cost), bisection_resumed_status=r.status.name)
    if r.status is Status.INTERRUPTED:
        return r, fields_
    return (r if r.success and r.cost > b.cost else b), fields_
