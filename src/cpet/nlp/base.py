"""The interface every NLP backend implements, and the best-iterate record.

An NLP is: minimize F0(z) subject to lbg ≤ F_{1:}(z) ≤ ubg and lbz ≤ z ≤ ubz,
with F and dF/dz from one Evaluator call.  A backend returns an NLPResult
with the same fields whatever solver ran.  When the solve is interrupted
(KeyboardInterrupt) or an evaluation turns NaN, the best iterate seen so far
is returned with a status that says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ProblemError

__all__ = ["NLP", "NLPResult", "backend", "BestIterate"]


@dataclass
class NLP:
    evaluator: object
    w: np.ndarray
    z0: np.ndarray
    lbz: np.ndarray
    ubz: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    scale: np.ndarray | None = None   # typical magnitude of each z entry (variable scaling)

    def typical(self) -> np.ndarray:
        return np.ones_like(self.z0) if self.scale is None else np.asarray(self.scale, dtype=float)

    def violation(self, F: np.ndarray, z: np.ndarray) -> float:
        g = F[1:]
        gv = np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0)
        zv = np.maximum(np.maximum(self.lbz - z, z - self.ubz), 0.0)
        return float(max(gv.max(initial=0.0), zv.max(initial=0.0)))


@dataclass
class NLPResult:
    z: np.ndarray
    f: float
    success: bool
    status: str          # "converged", "max_iter", "failed", "numerical", "interrupted"
    message: str
    nit: int
    nfev: int
    njev: int


class NumericalFailure(RuntimeError):
    """An evaluation returned NaN or inf; carries the decision vector."""

    def __init__(self, z):
        super().__init__("an evaluation returned NaN or inf")
        self.z = np.array(z)


def locate_nonfinite(evaluator, z, w) -> str:
    """Where the forward sweep first turns NaN/inf: the time and the states, for the status message."""
    try:
        t, X, _ = evaluator.trajectory(z, w)
    except Exception as exc:  # noqa: BLE001 - a diagnosis must not raise
        return f"the sweep could not be re-run ({exc})"
    bad = np.nonzero(~np.isfinite(X).all(axis=0))[0]
    if bad.size == 0:
        return "the states stay finite; a functional (cost or constraint) is NaN/inf"
    j = int(bad[0])
    names = [evaluator.problem.states[i] for i in np.nonzero(~np.isfinite(X[:, j]))[0]]
    last = j - 1 if j > 0 else 0
    finite = ", ".join(f"{n}={X[evaluator.problem.states.index(n), last]:.4g}" for n in names)
    return f"states {names} become NaN/inf after t = {t[last]:.6g} (last finite values: {finite})"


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


def backend(name_or_obj) -> object:
    """Resolve 'slsqp' / 'ipopt' / a backend class / a backend instance."""
    from .ipopt import IPOPT
    from .slsqp import SLSQP

    table = {"slsqp": SLSQP, "ipopt": IPOPT}
    if isinstance(name_or_obj, str):
        try:
            return table[name_or_obj.lower()]()
        except KeyError:
            raise ProblemError(f"nlp: unknown backend {name_or_obj!r}; use one of {sorted(table)}.") from None
    if isinstance(name_or_obj, type):
        return name_or_obj()
    if hasattr(name_or_obj, "solve"):
        return name_or_obj
    raise ProblemError(f"nlp: {name_or_obj!r} is not a backend; use 'slsqp' or 'ipopt'.")
