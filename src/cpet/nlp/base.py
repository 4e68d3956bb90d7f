"""The contract every NLP backend implements, its typed result, and the best-iterate record.

An NLP is: minimize F0(z) subject to lbg ≤ F_{1:}(z) ≤ ubg and lbz ≤ z ≤ ubz,
with F and dF/dz from one Evaluator call.  A backend is a subclass of
:class:`NLPBackend` (frozen configuration: its options) whose ``solve(nlp)``
returns an :class:`NLPResult` with the same fields whatever solver ran.  When the
solve is interrupted (KeyboardInterrupt) or an evaluation turns NaN, the best
iterate seen so far is returned with a status that says so.

Adding a backend: subclass NLPBackend in a new module of this package, set
``name``, implement ``solve``, and list the class in ``cpet.nlp.BACKENDS``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from enum import Enum

import numpy as np

__all__ = ["NLP", "NLPResult", "NLPStatus", "NLPBackend", "BestIterate", "NumericalFailure", "locate_nonfinite",
           "fixed_result"]

FIXED_FEASIBILITY = 1e-8   # constraint violation a fixed decision vector may have and still count as converged


class NLPStatus(Enum):
    """How one NLP solve ended.  The value is the message a person reads."""

    CONVERGED = "converged"
    ACCEPTABLE = "converged to the solver's looser acceptable tolerance only"
    MAX_ITER = "iteration limit reached"
    FAILED = "stopped without convergence"
    NUMERICAL = "NaN or inf in the functionals"
    INTERRUPTED = "interrupted by the user"

    @property
    def fatal(self) -> bool:
        """The outer loop cannot continue from this result (interrupt or numerical failure)."""
        return self in (NLPStatus.INTERRUPTED, NLPStatus.NUMERICAL)


@dataclass(frozen=True)
class NLP:
    """One NLP instance: the evaluator, strategy numbers w, data (x0, T, targets), start and bounds."""

    evaluator: object
    w: np.ndarray
    z0: np.ndarray
    lbz: np.ndarray
    ubz: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    scale: np.ndarray | None = None   # typical magnitude of each z entry (variable scaling)
    data: np.ndarray | None = None    # the evaluator's data vector; None: the problem's own
    lam_z0: np.ndarray | None = None  # multipliers of the bounds on z at z0 (a warm start); None: cold
    lam_g0: np.ndarray | None = None  # multipliers of the constraints at z0
    lam_lifted0: tuple | None = None  # a formulation's own multipliers at z0 (``cpet.shooting``); None: cold
    maxiter: int | None = None        # an iteration cap below the backend's own (a resume's budget); None: none

    def iterations(self, own: int) -> int:
        """The iteration limit of this solve for a backend whose own limit is ``own``."""
        return own if self.maxiter is None else min(own, int(self.maxiter))

    def typical(self) -> np.ndarray:
        """The typical magnitude of each z entry (variable scaling; ones when not given)."""
        return np.ones_like(self.z0) if self.scale is None else np.asarray(self.scale, dtype=float)

    def values(self, z) -> np.ndarray:
        """Every functional at z (the evaluator with this NLP's w and data)."""
        return self.evaluator.values(z, self.w, self.data)

    def values_and_jacobian(self, z):
        """(F, dF/dz) at z."""
        return self.evaluator.values_and_jacobian(z, self.w, self.data)

    def violation(self, F: np.ndarray, z: np.ndarray) -> float:
        """The largest violation of the constraint and variable bounds at (F, z)."""
        g = F[1:]
        gv = np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0)
        zv = np.maximum(np.maximum(self.lbz - z, z - self.ubz), 0.0)
        return float(max(gv.max(initial=0.0), zv.max(initial=0.0)))


@dataclass(frozen=True)
class NLPResult:
    """The outcome of one NLP solve, identical in shape for every backend."""

    z: np.ndarray
    f: float
    status: NLPStatus
    message: str
    nit: int
    nfev: int
    njev: int
    lam_z: np.ndarray | None = None   # multipliers at z of the bounds on z (None: the backend has none)
    lam_g: np.ndarray | None = None   # multipliers at z of the constraints
    lam_lifted: tuple | None = None   # a formulation's own multipliers (``cpet.shooting``: continuity rows)
    exact_hessian: bool = False       # Newton steps on the exact Hessian: a resume from z repeats them

    @property
    def success(self) -> bool:
        return self.status is NLPStatus.CONVERGED


class NLPBackend:
    """Base class of the NLP backends.  Subclasses set ``name`` and implement ``solve``.

    A backend instance is configuration only (its options); ``solve`` must not change
    it, so one instance serves many solves and threads.
    """

    name = "backend"

    def solve(self, nlp: NLP, callback=None) -> NLPResult:  # pragma: no cover - interface
        """Solve ``nlp``; ``callback(z)`` after each iteration; the same NLPResult fields for every backend."""
        raise NotImplementedError

    def check_size(self, n: int, m: int) -> None:
        """Raise OptionsError when an NLP of ``n`` variables and ``m`` constraints is beyond this backend
        (checked by ``solve()`` before anything is compiled); the base class accepts every size."""

    def settings(self) -> dict:
        """The backend's options."""
        if hasattr(self, "__dataclass_fields__"):
            return {f.name: getattr(self, f.name) for f in fields(self)}
        return {k: v for k, v in vars(self).items() if not k.startswith("_")}

    def __repr__(self) -> str:
        return f"{type(self).__name__}({', '.join(f'{k}={v!r}' for k, v in self.settings().items())})"


def fixed_result(nlp: NLP) -> NLPResult | None:
    """The result of an NLP with nothing to decide (no decision variable, or lbz = ubz for every one).

    Such an NLP's only candidate is z = lbz: it is optimal when it satisfies the constraints.
    An optimizer is not called (scipy's SLSQP fails on an empty bounds list, and on an all-fixed
    one returns without an iteration count).  None when some variable is free.
    """
    z0 = np.asarray(nlp.z0, dtype=float)
    if z0.size and not np.all(nlp.lbz == nlp.ubz):
        return None
    z = np.clip(z0, nlp.lbz, nlp.ubz)
    F = nlp.values(z)
    ev = nlp.evaluator
    nfev, njev = getattr(ev, "nfev", 1), getattr(ev, "njev", 0)
    if not np.all(np.isfinite(F)):
        return NLPResult(z, float(F[0]), NLPStatus.NUMERICAL, "every decision variable is fixed and the functionals "
                         f"are NaN or inf there: {locate_nonfinite(nlp, z)}", 0, nfev, njev)
    viol = nlp.violation(F, z)
    if viol <= FIXED_FEASIBILITY:
        return NLPResult(z, float(F[0]), NLPStatus.CONVERGED, "every decision variable is fixed; the fixed point "
                         "satisfies the constraints", 0, nfev, njev)
    return NLPResult(z, float(F[0]), NLPStatus.FAILED, f"every decision variable is fixed and the fixed point violates "
                     f"the constraints by {viol:.3g}; widen the bounds that fix them", 0, nfev, njev)


class NumericalFailure(RuntimeError):
    """An evaluation returned NaN or inf; carries the decision vector."""

    def __init__(self, z):
        super().__init__("an evaluation returned NaN or inf")
        self.z = np.array(z)


def locate_nonfinite(nlp: NLP, z) -> str:
    """Where the forward sweep first turns NaN/inf: the time and the states, for the status message."""
    evaluator = nlp.evaluator
    try:
        t, X, _ = evaluator.trajectory(z, nlp.w, nlp.data)
    except Exception as exc:  # noqa: BLE001 - a diagnosis must not raise
        return f"the sweep could not be re-run ({exc})"
    bad = np.nonzero(~np.isfinite(X).all(axis=0))[0]
    if bad.size == 0:
        return "the states stay finite; a functional (cost or constraint) is NaN/inf"
    j = int(bad[0])
    names = [evaluator.problem.states[i] for i in np.nonzero(~np.isfinite(X[:, j]))[0]]
    last = j - 1 if j > 0 else 0
    finite = ", ".join(f"{n}={X[evaluator.problem.states.index(n), last]:.4g}" for n in names)
    return (f"states {names} become NaN/inf after t = {t[last]:.6g} (last finite values: {finite}); "
            "if the states grow without bound there, the dynamics may be faster than the NLP's fixed-step "
            "integrator can follow: raise ControlGrid(steps=...) (a stable step needs step × the fastest "
            "rate below about 2.8 for RK4)")


class BestIterate:
    """Keeps the best iterate seen: feasible with the lowest objective, else least violation."""

    def __init__(self, nlp: NLP, tol: float = 1e-6):
        self.nlp, self.tol = nlp, tol
        self.z, self.f, self.viol = np.array(nlp.z0, dtype=float), np.inf, np.inf

    def offer(self, z, F) -> None:
        if not np.all(np.isfinite(F)):
            return
        v = self.nlp.violation(F, z)
        better = (v <= self.tol and (self.viol > self.tol or F[0] < self.f)) or (self.viol > self.tol and v < self.viol)
        if better:
            self.z, self.f, self.viol = np.array(z, dtype=float), float(F[0]), v

    def result(self, status: NLPStatus, message: str, nit: int, evaluator) -> NLPResult:
        return NLPResult(self.z, self.f, status, message, nit, evaluator.nfev, evaluator.njev)


def with_iterations(res: NLPResult, nit: int, message: str | None = None) -> NLPResult:
    """``res`` with another iteration count (and message)."""
    return replace(res, nit=int(nit), message=res.message if message is None else message)
