"""Pointwise enforcement with margins: the continuous constraints at every RK stage point.

Not a strategy of the thesis: this is what a user of direct collocation or multiple shooting
does.  Each continuous constraint g_i(t, x, u, p) ≤ 0 becomes the NLP inequalities

    g_i(t_j, x_j, u_j, p) + η_i ≤ 0     at every stage point j of the RK sweep and at T,

(``FunctionalSet.add_pointwise``: the stage states, controls and times the integrands of
transcription and penalty see), with exact gradients by AD of the same sweep.  There is no
smoothing parameter and no penalty weight, so an outer step is one NLP solve, judged by
verify() (the dense DOP853 re-simulation on the user's own functions):

* verified feasible and converged: done (SUCCESS); a margin wider than the gap it covers is
  first lowered once and the NLP solved again (``Margins.relax``);
* feasible after an early NLP stop: the iterate is kept (FEASIBLE) and the NLP resumed, up to
  ``max_retries`` times in a row unless a resume made no progress (``stalled_resume``; after a
  Newton solve's acceptable stop with a capped budget, ``resume_maxiter``);
* violated: a terminal target missed by the RK grid's own discretization error shifts the
  NLP's targets (``defect``); a violation between stage points raises η_i by 1.5× the gap
  (``Margins.raise_for``) and the NLP is solved again from the last point; an NLP that stopped
  early is resumed up to ``max_retries`` times; when none applies the margins stop helping and
  the loop ends with what is known: the last verified iterate if there is one, else the
  violated point with ``judge``'s status (never SUCCESS unverified).

Compared (docs/strategies.md) with the thesis' three: constraint transcription (the MISER
method, (2.8)-(2.12)), the penalty scheme of Algorithm 4.1 and the exact penalty of
Chapter 5 (5.29)-(5.32), which impose the same g ≤ 0 through integrals of it.

``margin0`` is a margin given from the start (a collocation user's back-off); recorded numbers
per outer step: ``margin`` (the largest η_i).  ``warm()`` is the strategy itself: it has no loose
starting parameters that could pull a good start away from the constraint boundary.

A margin applies at every point, t = 0 and T included: where a fixed initial or terminal state
sits on its bound (the crane: x5(0) = −1, x4(T) = 2.5) a raised margin of that constraint cannot
be met at that point, whereas the integral strategies give a single point no weight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control_constraints import impose
from ..errors import OptionsError
from ..records import Action
from ..solution import Status
from .base import (Context, Outcome, Strategy, budget, classify, judge, number, resume_maxiter, stalled_resume,
                   step_record, stopped)
from .defect import corrected_targets
from .direct import base_functionals
from .margins import Margins

__all__ = ["Pointwise"]


@dataclass(frozen=True)
class Pointwise(Strategy):
    """g_i + η_i ≤ 0 at every RK stage point, η raised where verify() finds a violation between
    points (module docstring; a collocation-style enforcement, not in the thesis).

    Parameters
    ----------
    margin0 : the margin η_i every constraint starts with (≥ 0; default 0).
    max_outer : outer-step budget (NLP solves).
    max_retries : how often an NLP that stopped early is resumed in a row.
    """

    name = "pointwise"
    margin0: float = 0.0
    max_outer: int = 12
    max_retries: int = 2

    def __post_init__(self):
        own = "Pointwise"
        object.__setattr__(self, "margin0", number(own, "margin0", self.margin0, lambda v: v >= 0,
                                                   "give the starting margin η ≥ 0, e.g. 0 or 1e-4"))
        object.__setattr__(self, "max_outer", budget(own, self.max_outer))
        r = self.max_retries
        if isinstance(r, bool) or not isinstance(r, (int, np.integer)) or r < 0:
            raise OptionsError(f"{own}.max_retries: got {r!r}; give an integer ≥ 0 (resumes of an NLP that "
                               f"stopped early).")
        object.__setattr__(self, "max_retries", int(r))

    def margin_offset(self, problem) -> int:
        """Where the margins η start in the strategy numbers w: they are all of w."""
        return 0

    def functionals(self, layout):
        """The cost, the standard constraints, and g_i + η_i ≤ 0 at every stage point and at T."""
        pb = layout.problem
        if not pb.path:
            raise OptionsError("strategy: 'pointwise' imposes continuous constraints and the problem has none; "
                               "use strategy='direct'.")
        fs, J = base_functionals(layout, n_w=len(pb.path), w_names=[f"eta[{g.name}]" for g in pb.path])
        fs.set_objective(J)
        for _, g, expr in impose(fs, Margins.exprs(fs, self.margin_offset(pb))):
            fs.add_pointwise(f"pointwise[{g.name}]", expr)
        return fs

    def run(self, ctx: Context) -> Outcome:
        """The outer loop (module docstring)."""
        margins = Margins.of(ctx.problem, self.margin_offset(ctx.problem))
        margins.eta[:] = self.margin0
        data, z = np.array(ctx.data, dtype=float), ctx.z0
        best, retries, resumed, cap = None, 0, None, None
        res = ver = w = None
        for _ in range(self.max_outer):
            w = margins.eta.copy()
            res = ctx.solve_nlp(w, z, data=data, maxiter=cap)
            ver = ctx.verify(res.z)
            action = classify(ctx, res, ver)
            ctx.record(step_record(ctx, {"margin": margins.largest}, res, ver, action))
            if action is Action.STOP:
                return stopped(res, ver, w, best, ctx.tol)
            z = res.z
            resume = retries < self.max_retries and not stalled_resume(resumed, res, ver)
            retries, resumed = (retries + 1, (res.f, ver.max_violation)) if resume else (0, None)
            cap = resume_maxiter(res) if resume else None
            if action in (Action.ACCEPT, Action.RETRY):
                best = (res.z, w, *judge(res, ver, ctx.tol))
                ctx.keep(res.z, w, ver)
                if action is Action.RETRY and resume:
                    continue
                retries, resumed, cap = 0, None, None
                if margins.relax(ctx, ver):
                    continue
                return Outcome(*best)
            shifted = corrected_targets(ctx, res.z, w, data, ver)
            if shifted is not None or margins.raise_for(ctx, res.z, w, data, ver):
                data = data if shifted is None else shifted
                retries, resumed, cap = 0, None, None
            elif res.success or not resume:
                break
        return self._final(ctx, res, ver, w, best, margins)

    def _final(self, ctx, res, ver, w, best, margins) -> Outcome:
        """The last verified iterate with its own status, else the last point with what is known of it."""
        steps = len(ctx.steps)
        if best is not None:
            z, w, status, message = best
            return Outcome(z, w, status, f"{message}; the last verified iterate is kept (outer steps after it "
                                         f"ended violated, largest η = {margins.largest:.3g})")
        status, message = judge(res, ver, ctx.tol)
        if ver.ok and ver.max_violation > ctx.tol and status is not Status.VERIFY_FAILED:
            name, v, t = ver.worst()      # judge names the worst item only for a converged NLP
            message = f"{message}; {name} violated by {v:.3g} at t = {t:.6g} (tolerance {ctx.tol:g})"
        return Outcome(res.z, w, status, f"{message}; margins stopped helping after {steps} outer steps "
                                         f"(largest η = {margins.largest:.3g})")
