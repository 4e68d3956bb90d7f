"""Constraint transcription of all-time-step constraints, (2.8)-(2.12), and Algorithm 2.1.

Each h_i(k, x(k), u(k)) ≤ 0, k = 0..M−1, is replaced by the smooth L_{i,ε}(h_i) of (2.8);
the canonical constraint (2.9)-(2.10) is

    G_ε(u) = −ε/4 + Σ_i Σ_k L_{i,ε}(h_i(k)) ≤ 0,

and by Lemma 2.1 any u with G_ε(u) ≤ 0 meets every h_i(k) ≤ 0 exactly.
It is handed to the NLP as written.  (Dividing it by ε gives the same feasible
set, but with curvature 1/(2ε²) instead of 1/(2ε); SLSQP then stalls on the
logistics example, so it is not done.)  ``grouping="each"`` gives one such constraint per h_i instead of
one for all (Lemma 2.1 holds for each).  ε is the single strategy number w:
an input of the compiled functions, so the outer loop never rebuilds.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import ProblemError
from ..solution import Status
from ..strategies.base import judge, worst_constraint
from .functionals import DiscreteFunctionals
from .problem import DiscreteProblem

__all__ = ["Transcription", "smoothed"]


def smoothed(h, eps):
    """L_ε(h) of (2.8): 0 below −ε, (h + ε)²/(4ε) on [−ε, ε], h above ε (C¹ in h)."""
    return ca.if_else(h < -eps, 0, ca.if_else(h <= eps, (h + eps) ** 2 / (4 * eps), h))


class Transcription:
    """Algorithm 2.1: solve Q2(ε) for ε = ε0, ε0/10, ... while ε ≥ ε_min, warm-starting each solve.

    Parameters
    ----------
    eps0 : first ε (Remark 2.2: 1e-2).
    factor : ε ← ε / factor after each solve (10).
    eps_min : stop once ε < eps_min (Remark 2.2: 1e-7).
    grouping : "each" (default: one constraint G_{i,ε} ≤ 0 per h_i, the "i = 1..N2" of (2.12)) or
        "all" (one constraint for every h_i together, (2.9)-(2.10)).  Lemma 2.1 holds for both;
        "each" gives SLSQP one multiplier per constraint and converges in fewer iterations.
    cost_rtol : the thesis' stopping test (Section 2.5: "the change in the cost function value is
        negligible"): when the SQP at the last ε stops without certifying convergence (iteration
        limit, line-search failure) but its iterate meets every constraint at every k and its cost
        differs from the previous outer step's by at most cost_rtol (relative), the outer loop
        counts as converged; the Solution's message says so.
    """

    name = "transcription"

    def __init__(self, eps0: float = 1e-2, factor: float = 10.0, eps_min: float = 1e-7, grouping: str = "each",
                 cost_rtol: float = 1e-6):
        if not (np.isfinite(eps0) and eps0 > 0):
            raise ProblemError(f"Transcription.eps0: got {eps0}; give a positive number such as 1e-2.")
        if not (np.isfinite(factor) and factor > 1):
            raise ProblemError(f"Transcription.factor: got {factor}; give a number > 1 such as 10.")
        if not (np.isfinite(eps_min) and 0 < eps_min <= eps0):
            raise ProblemError(f"Transcription.eps_min: got {eps_min}; give a number with 0 < eps_min ≤ eps0 = {eps0}.")
        if grouping not in ("all", "each"):
            raise ProblemError(f"Transcription.grouping: got {grouping!r}; use 'all' (thesis (2.9)) or 'each'.")
        if not (np.isfinite(cost_rtol) and cost_rtol >= 0):
            raise ProblemError(f"Transcription.cost_rtol: got {cost_rtol}; give a number ≥ 0 such as 1e-6 (0 disables the test).")
        self.eps0, self.factor, self.eps_min, self.grouping = float(eps0), float(factor), float(eps_min), grouping
        self.cost_rtol = float(cost_rtol)

    def schedule(self) -> list[float]:
        """ε of every outer step: ε0, ε0/factor, ... down to the last one ≥ eps_min (Algorithm 2.1)."""
        out, j = [], 0
        while self.eps0 / self.factor ** j >= self.eps_min * (1 - 1e-12):
            out.append(self.eps0 / self.factor ** j)
            j += 1
        return out

    def functionals(self, problem: DiscreteProblem) -> DiscreteFunctionals:
        """Cost, the user's canonical constraints, then G_ε ≤ 0 (one, or one per h_i), (2.9)-(2.12)."""
        fs = DiscreteFunctionals(problem, n_w=1, w_names=("eps",))
        fs.add_cost()
        fs.add_canonical()
        eps = fs.w[0]
        h = fs.step_values()
        terms = [smoothed(h[i], eps) for i in range(h.numel())]
        if self.grouping == "all":
            fs.add("G_eps", -0.25 * eps, ca.sum1(ca.vertcat(*terms)), -np.inf, 0.0)
        else:
            for name, term in zip(problem.step_names(), terms):
                fs.add(f"G_eps[{name}]", -0.25 * eps, term, -np.inf, 0.0)
        return fs

    def settings(self) -> dict:
        return {"eps0": self.eps0, "factor": self.factor, "eps_min": self.eps_min, "grouping": self.grouping,
                "cost_rtol": self.cost_rtol}

    def status(self, res, ver: dict, rows: list, tol: float) -> tuple[Status, str]:
        """The Status of the outer loop from its last NLP result, exact check and outer rows."""
        status, message = judge(res, ver, tol)
        stalled = res.status in ("max_iter", "failed") and ver.get("ok", False) and ver["max_violation"] <= tol
        if stalled and len(rows) >= 2 and self.cost_rtol > 0:
            change = abs(rows[-1]["cost"] - rows[-2]["cost"]) / max(abs(rows[-1]["cost"]), 1e-300)
            if change <= self.cost_rtol and rows[-2]["violation"] <= tol:
                return Status.SUCCESS, (f"outer loop converged: at eps = {rows[-1]['eps']:g} the SQP stopped with "
                                        f"'{res.message}', but every constraint holds at every k (max violation "
                                        f"{ver['max_violation']:.2e}) and the cost changed by {change:.1e} (relative) "
                                        f"from eps = {rows[-2]['eps']:g}")
        if status in (Status.NLP_FAILED, Status.MAX_ITER) and ver.get("ok", False) and ver["max_violation"] > tol:
            name, v, k = worst_constraint(ver)
            return Status.INFEASIBLE, (f"{name} violated by {v:.3g} at k = {k:g} after the last outer step "
                                       f"(eps = {rows[-1]['eps']:g}; SQP: '{res.message}')")
        return status, message

    def __repr__(self) -> str:
        return "Transcription(" + ", ".join(f"{k}={v!r}" for k, v in self.settings().items()) + ")"
