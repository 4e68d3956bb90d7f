"""The outer loop shared by transcription, penalty and exact penalty.

One NLP solve per outer step, each judged by verify():

* converged and verified feasible (ACCEPT), or feasible after an early NLP stop (RETRY,
  solved again up to ``max_retries`` times unless a resume made no progress,
  ``base.stalled_resume``; after a Newton solve's acceptable stop with a capped budget,
  ``base.resume_maxiter``): the iterate is kept; a margin wider than the
  gap it covers is lowered once (``Margins.relax``), else the strategy ``refine``s its
  parameters (ε ← ε/10) or ends;
* violated: a terminal error that is the RK grid's own discretization error shifts the
  NLP's targets (``defect``); a violation between grid points raises the constraint's
  margin (``Margins.raise_for``); otherwise the strategy ``tighten``s (γ, δ);
* two failed NLP solves in a row that leave the violation uncut, before any step verified
  feasible, trigger one least-violation phase (``least_violation``); a problem that stays
  violated ends infeasible at the least violation reached, its worst item named.

A subclass implements ``parameters``, ``w``, ``values``, ``refine`` and ``tighten`` on the
per-solve :class:`ContinuationState` (and ``adjust_start`` when it moves its own decision
variables between steps).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from ..nlp.base import NLPResult
from ..records import Action
from ..solution import Status
from ..verification import Verification
from .base import Context, Outcome, Strategy, classify, resume_maxiter, stalled_resume, step_record, stopped
from .defect import corrected_targets
from .least_violation import least_violation, least_violation_evaluator
from .margins import Margins

__all__ = ["ContinuationStrategy", "ContinuationState", "curable_violations"]


@dataclass
class ContinuationState:
    """The per-solve state of a continuation: its parameters, margins, NLP data, the best iterate."""

    params: dict
    margins: Margins
    data: np.ndarray
    z: np.ndarray
    best: tuple | None = None           # (z, w, status, message) of the last verified step
    least: tuple | None = None          # (z, w, Verification) of least violation
    stuck: tuple | None = None          # (violation, not cut) of the last failed NLP
    phased: bool = False                # a least-violation phase ran
    seen_feasible: bool = False         # some step verified feasible: no least-violation phase
    retries: int = 0
    resumed: tuple | None = None        # (objective, max violation) of the solve a retry resumes
    resume_cap: int | None = None       # the iteration cap of that retry (``base.resume_maxiter``)
    lv_converged: bool = False          # the least-violation phase ran and its NLP converged
    lv_evaluator: object = field(default=None, repr=False)


class ContinuationStrategy(Strategy):
    """Base of the thesis' continuation strategies (module docstring)."""

    max_retries: ClassVar[int] = 2

    # -- what a subclass implements --------------------------------------------------
    def parameters(self, ctx: Context) -> dict:  # pragma: no cover - interface
        """The strategy's parameters at the first outer step (ε, γ, δ, ...)."""
        raise NotImplementedError

    def w(self, state: ContinuationState) -> np.ndarray:  # pragma: no cover - interface
        """The strategy numbers w of the next NLP solve."""
        raise NotImplementedError

    def values(self, state: ContinuationState, res: NLPResult) -> dict:
        """The strategy's numbers recorded with an outer step."""
        return {k: v for k, v in state.params.items() if isinstance(v, float)}

    def refine(self, state: ContinuationState) -> bool:  # pragma: no cover - interface
        """After a verified step: update the parameters; False when finished."""
        raise NotImplementedError

    def tighten(self, state: ContinuationState, ver: Verification) -> bool:  # pragma: no cover - interface
        """After a violated step: update the parameters; False when the budget is exhausted."""
        raise NotImplementedError

    def adjust_start(self, state: ContinuationState, z: np.ndarray) -> np.ndarray:
        """The start of the next NLP solve (a strategy may reset its own variables here)."""
        return z

    def margin_offset(self, problem) -> int:
        """Where the margins η start in the strategy numbers w."""
        return 0

    # -- the loop ----------------------------------------------------------------------
    def init(self, ctx: Context) -> ContinuationState:
        """The per-solve state: parameters, margins, the NLP data, the start."""
        return ContinuationState(self.parameters(ctx), Margins.of(ctx.problem, self.margin_offset(ctx.problem)),
                                 np.array(ctx.data, dtype=float), ctx.z0)

    def run(self, ctx: Context) -> Outcome:
        """The outer loop (module docstring)."""
        state = self.init(ctx)
        res = ver = w = None
        for _ in range(self.max_outer):
            w = self.w(state)
            if state.stuck is not None and state.stuck[1] and not (state.phased or state.seen_feasible):
                done, go_on, res, ver = self._least_violation_phase(ctx, state, w)
                if done is not None:
                    return done
                if not go_on:
                    break
                continue
            state.z = self.adjust_start(state, state.z)
            res = ctx.solve_nlp(w, state.z, data=state.data, maxiter=state.resume_cap)
            ver = ctx.verify(res.z)
            action = classify(ctx, res, ver)
            ctx.record(step_record(ctx, self.values(state, res), res, ver, action))
            if action is Action.STOP:
                return self._stopped(state, res, ver, w, ctx.tol)
            state.z = res.z
            if not self._after(ctx, state, res, ver, w, action):
                break
        return self._final(ctx, state, res, ver, w)

    def _after(self, ctx, state, res, ver, w, action) -> bool:
        """Update the state after a solve; False ends the loop."""
        state.seen_feasible = state.seen_feasible or action in (Action.ACCEPT, Action.RETRY)
        if action is Action.RETRY and state.retries < self.max_retries and not stalled_resume(state.resumed, res, ver):
            state.retries += 1
            state.resumed, state.resume_cap = (res.f, ver.max_violation), resume_maxiter(res)
            return True
        state.retries, state.resumed, state.resume_cap = 0, None, None
        if action is Action.VIOLATED:
            state.least = _less(state.least, res.z, w, ver)
            if not res.success:           # two failed NLP solves in a row, the violation not cut by 10 %
                v = ver.max_violation
                state.stuck = (v, state.stuck is not None and v > 0.9 * state.stuck[0])
            else:
                state.stuck = None
        else:
            state.stuck = None
        if action in (Action.ACCEPT, Action.RETRY):
            converged = action is Action.ACCEPT
            note = "" if converged else f"; the NLP did not converge: {res.message}"
            state.best = (res.z, w, Status.SUCCESS if converged else Status.FEASIBLE,
                          f"verified feasible, max violation {ver.max_violation:.2e}{note}")
            ctx.keep(res.z, w, ver)
            if state.margins.relax(ctx, ver):
                return True               # a margin wider than the gap it covers: solve again
            return self.refine(state)
        shifted = corrected_targets(ctx, res.z, w, state.data, ver)
        if shifted is not None:
            state.data = shifted          # the RK grid's own terminal error: resume, parameters unchanged
            return True
        return state.margins.raise_for(ctx, res.z, w, state.data, ver) or self.tighten(state, ver)

    def _least_violation_phase(self, ctx, state, w):
        """One least-violation step: (Outcome to return or None, whether to go on, result, verification)."""
        state.phased = True
        if state.lv_evaluator is None:
            state.lv_evaluator = least_violation_evaluator(ctx.layout)
        res, ver = least_violation(ctx, state.lv_evaluator, state.z)
        state.lv_converged = res.success
        ctx.record(step_record(ctx, self.values(state, res), res, ver, Action.LEAST_VIOLATION))
        if classify(ctx, res, ver) is Action.STOP:
            return self._stopped(state, res, ver, w, ctx.tol), False, res, ver
        state.least = _less(state.least, res.z, w, ver)
        if ver.max_violation > max(ctx.tol, 0.1 * state.stuck[0]):
            return None, False, res, ver  # the violation cannot be cut (locally): infeasible
        state.z, state.stuck = res.z, None  # feasible or nearly: go on from the restored point
        return None, True, res, ver

    def _stopped(self, state, res, ver, w, tol) -> Outcome:
        return stopped(res, ver, w, state.best, tol)

    def _final(self, ctx, state, res, ver, w) -> Outcome:
        if state.best is not None:
            return Outcome(*state.best)
        z, w, ver = state.least if state.least is not None else (res.z, w, ver)
        steps = len(ctx.steps)
        if ver.max_violation <= ctx.tol:   # e.g. the least-violation phase's point, never solved optimally
            return Outcome(z, w, Status.FEASIBLE, f"verified feasible (max violation {ver.max_violation:.2e}), but "
                                                  f"the outer budget ended after {steps} steps before an optimal solve")
        name, v, t = ver.worst()
        known = ("the least violation reached: a least-violation phase converged there" if state.lv_converged else
                 "no feasible point found; this is the least violation among the iterates, not a proven minimum")
        return Outcome(z, w, Status.INFEASIBLE, f"{name} still violated by {v:.3g} at t = {t:.6g} after {steps} outer "
                                                f"steps ({known})")


def _less(least, z, w, ver):
    """The (z, w, Verification) of least maximum violation: ``least`` or the new one."""
    if least is None or ver.max_violation < least[2].max_violation:
        return (z, w, ver)
    return least


def curable_violations(ver: Verification, names) -> list[int]:
    """Indices of the constraints ``names`` that verify() found violated, except terminal residuals.

    When a terminal target sits on a state bound (crane: x4(1) = 2.5 with x4 ≤ 2.5) and the NLP
    stopped before its equality constraints converged, the bound's worst violation is at t = T
    and equals the terminal residual; a heavier penalty (γ) cannot cure it, it only forces the
    state off the bound *before* T and makes the NLP harder.  Such constraints are left out.
    """
    terminal = ver.terminal_error
    out = []
    for i, name in enumerate(names):
        c = ver.constraints.get(name)
        if c is None:
            continue
        at_end = abs(c.t - ver.T) <= 1e-9 * max(1.0, abs(ver.T))
        if c.max > 0 and not (at_end and c.max <= terminal * (1 + 1e-6) + 1e-15):
            out.append(i)
    return out
