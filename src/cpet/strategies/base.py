"""The strategy contract: frozen configuration, an explicit per-solve state, a context to call.

A strategy decides how continuous inequality constraints g ≤ 0 enter the NLP and runs
the outer loop around the NLP solves.  To add one, subclass :class:`Strategy` in a new
module of ``cpet.strategies`` and list it in ``cpet.strategies.STRATEGIES``:

* it is a frozen dataclass: its fields are its settings, validated in ``__post_init__``
  (``number`` and ``budget`` give the standard messages); it never changes during a solve;
* ``functionals(layout)`` builds the NLP's functionals (``cpet.functionals.FunctionalSet``):
  objective first, then constraints; numbers that change between outer steps (ε, γ, δ)
  are strategy inputs ``w``, its own decision variables (the ε of the exact penalty) are
  ``e`` (``n_extra`` of them, bounded by ``extra_bounds()``);
* ``run(ctx)`` runs the outer loop and returns an :class:`Outcome`.  Everything it needs
  comes from ``ctx`` (the :class:`Context` protocol: solve an NLP, verify, record a step,
  keep the best verified iterate); its per-solve state is an object it creates and threads
  through its own methods, never an attribute of the strategy;
* ``warm()`` returns the same strategy with settings for a start from a good solution.

The continuation strategies of the thesis share one outer loop (``ContinuationStrategy``
in ``continuation.py``); a new continuation implements only its parameter updates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import ClassVar, Protocol

import numpy as np

from ..errors import OptionsError
from ..frozen import FrozenDict, freeze
from ..nlp.base import NLPResult, NLPStatus
from ..records import Action, OuterStep
from ..solution import Status
from ..verification import Verification

__all__ = ["Strategy", "Context", "Outcome", "judge", "classify", "number", "budget", "stalled_resume",
           "resume_maxiter"]

#: A resumed NLP solve that moved its objective by at most this (relative) without lowering the
#: violation made no progress, and resuming it again repeats the same stall: IPOPT at δ = 1e9 on
#: the zoo's bryson-denham ran 1000 iterations and changed the objective by 1e-12 relative.
RESUME_PROGRESS = 1e-9
#: The iteration budget of a resume after IPOPT with the exact Hessian stopped at its acceptable level
#: (its looser tolerances met for 15 iterations in a row, its own not): such a resume converged in
#: 6 iterations on the zoo's van-der-pol-state (time-scaled, exact penalty) and made no progress in
#: 1000 on bryson-denham at δ = 1e9.
ACCEPTABLE_RESUME_MAXITER = 100


class Context(Protocol):
    """What a strategy may use during a solve; ``solve()`` builds it.

    Attributes: ``problem``, ``layout``, ``evaluator`` (values and trajectories on
    request), ``z0``, ``lbz``, ``ubz`` (start and bounds of z), ``data`` (x0, fixed T,
    terminal targets: the evaluator's data vector), ``tol`` (verify()'s feasibility tolerance).
    """

    problem: object
    layout: object
    evaluator: object
    z0: np.ndarray
    lbz: np.ndarray
    ubz: np.ndarray
    data: np.ndarray
    tol: float

    def solve_nlp(self, w, z0, *, lbz=None, ubz=None, data=None, evaluator=None, maxiter=None) -> NLPResult:
        """One NLP solve of the strategy's functionals (or of ``evaluator``'s) with numbers w from z0;
        ``maxiter`` caps the backend's iteration limit for this solve (None: its own)."""

    def verify(self, z) -> Verification:
        """verify() of decision vector z; with the screened inner check (``cpet.screen``, the default) a z
        found violated on the screen gets the screened record: verify()'s numbers, no between-sample bound."""

    def record(self, step: OuterStep) -> None:
        """Record one outer step (it reaches Solution.outer and the progress callback)."""

    def keep(self, z, w, ver=None) -> None:
        """The last verified iterate (and its Verification): what an interrupted solve returns."""

    @property
    def steps(self) -> tuple:
        """The outer steps recorded so far."""


@dataclass(frozen=True)
class Outcome:
    """What ``Strategy.run`` returns: the final decision vector, its strategy numbers, the status.

    ``report`` holds what a strategy proves beyond the status (a bisection's bracket),
    named in that strategy's docstring; it reaches ``Solution.strategy_report``.
    """

    z: np.ndarray
    w: np.ndarray
    status: Status
    message: str
    report: FrozenDict = field(default_factory=FrozenDict)

    def __post_init__(self):
        object.__setattr__(self, "report", freeze(self.report))


def number(owner: str, name: str, value, ok=lambda v: v > 0, rule: str = "give a finite number > 0") -> float:
    """A strategy setting as a float, or an OptionsError naming ``owner.name`` and the rule."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if isinstance(value, bool) or not (np.isfinite(v) and ok(v)):
        raise OptionsError(f"{owner}.{name}: got {value!r}; {rule}.")
    return v


def budget(owner: str, value) -> int:
    """The outer-step budget max_outer: an integer ≥ 1."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise OptionsError(f"{owner}.max_outer: got {value!r}; give an integer ≥ 1 (the outer-step budget).")
    return int(value)


@dataclass(frozen=True)
class Strategy:
    """Base class (see the module docstring for the contract)."""

    name: ClassVar[str] = "strategy"
    n_extra: ClassVar[int] = 0

    def functionals(self, layout):  # pragma: no cover - interface
        """The NLP's functionals on ``layout``: objective first, then the constraints."""
        raise NotImplementedError

    def extra_bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lower, upper, initial guess) of the strategy's own decision variables."""
        return np.zeros(0), np.zeros(0), np.zeros(0)

    def run(self, ctx: Context) -> Outcome:  # pragma: no cover - interface
        """Run the outer loop on ``ctx``; return the Outcome."""
        raise NotImplementedError

    def warm(self) -> "Strategy":
        """The same strategy for a warm start from a good solution (tight starting parameters).

        A continuation that restarts from loose parameters (large ε, small penalty)
        first pulls a good initial point away from the constraint boundary and
        can settle in a worse local minimum; observed on Example 5.3 (46.9 instead of 45.7).
        """
        return self

    def settings(self) -> dict:
        """The strategy's settings (its dataclass fields)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def classify(ctx: Context, res: NLPResult, ver: Verification) -> Action:
    """What an outer loop should do after one NLP solve.

    STOP (interrupted or numerical failure, or the re-simulation failed), ACCEPT
    (converged and verified feasible), RETRY (feasible but the NLP stopped early), VIOLATED.
    """
    if res.status.fatal or not ver.ok:
        return Action.STOP
    if ver.max_violation <= ctx.tol:
        return Action.ACCEPT if res.success else Action.RETRY
    return Action.VIOLATED


def judge(res: NLPResult, ver: Verification, tol: float) -> tuple[Status, str]:
    """The Status of one NLP result given its verify() report.

    SUCCESS only for a converged NLP whose point verify() found feasible; FEASIBLE for a verified
    point of an NLP that did not converge (not proven optimal); otherwise what went wrong.
    """
    if res.status is NLPStatus.INTERRUPTED:
        return Status.INTERRUPTED, res.message
    if res.status is NLPStatus.NUMERICAL:
        return Status.NUMERICAL, res.message
    if not ver.ok:
        return Status.NUMERICAL, ver.message or "re-simulation failed"
    feasible = ver.max_violation <= tol
    if res.success and feasible:
        return Status.SUCCESS, f"{res.message}; max violation {ver.max_violation:.2e}"
    if feasible:
        return Status.FEASIBLE, f"{res.message}; max violation {ver.max_violation:.2e}"
    if res.success:
        name, v, t = ver.worst()
        return Status.VERIFY_FAILED, f"{name} violated by {v:.3g} at t = {t:.6g} (tolerance {tol:g})"
    if res.status is NLPStatus.MAX_ITER:
        return Status.MAX_ITER, res.message
    return Status.NLP_FAILED, res.message


def resume_maxiter(res: NLPResult) -> int | None:
    """The iteration cap of the resume of ``res``: ``ACCEPTABLE_RESUME_MAXITER`` after Newton steps on
    the exact Hessian stopped at the solver's acceptable level, else None (the backend's own limit;
    a quasi-Newton solve, SLSQP or IPOPT's limited-memory Hessian, restarts its model when resumed)."""
    return ACCEPTABLE_RESUME_MAXITER if res.status is NLPStatus.ACCEPTABLE and res.exact_hessian else None


def stalled_resume(resumed: tuple | None, res: NLPResult, ver: Verification) -> bool:
    """Whether ``res``, the solve that resumed an early-stopped one whose (objective, max violation)
    is ``resumed`` (None: ``res`` resumed nothing), made no progress (``RESUME_PROGRESS``)."""
    if resumed is None:
        return False
    f0, v0 = resumed
    same_objective = abs(res.f - f0) <= RESUME_PROGRESS * max(1.0, abs(f0))
    return bool(same_objective and ver.max_violation >= 0.99 * v0)


def stopped(res: NLPResult, ver: Verification, w, best: tuple | None, tol: float) -> Outcome:
    """The Outcome of an outer loop that must stop (``classify`` said STOP): ``judge``'s status of
    this NLP result, with the last verified iterate ``best`` = (z, w) when there is one."""
    status, message = judge(res, ver, tol)
    if best is not None:
        return Outcome(best[0], best[1], status, message + "; the last verified iterate is kept")
    return Outcome(res.z, w, status, message)


def step_record(ctx: Context, values: dict, res: NLPResult, ver: Verification, action: Action | None) -> OuterStep:
    """The OuterStep of one NLP solve and its verify() (numbered after the steps so far)."""
    return OuterStep(step=len(ctx.steps) + 1, cost=ver.cost, objective=float(res.f), violation=ver.max_violation,
                     nit=res.nit, nlp_status=res.status, action=action, values=values)


def is_nan(x) -> bool:
    return isinstance(x, float) and math.isnan(x)
