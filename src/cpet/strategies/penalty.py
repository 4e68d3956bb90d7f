"""The Chapter 4 penalty scheme, Algorithm 4.1.

    minimize  J + γ Σ_i ∫_0^1 L_ε(g_i + η_i) ds      (4.23)

with only terminal equalities (and canonical constraints) kept as
constraints.  γ ← 10γ until verify() finds every constraint met; then
ε ← ε/10, until ε ≤ eps_min.  η_i are the between-grid-point margins
(``base.Margins``).

Choice, stated: the integral is taken in scaled time s, as the exact
penalty's Δ (5.30) is.  Without time scaling ds = dt/T, so this is (4.23)
with γ rescaled by 1/T; with time scaling it keeps a constraint violated on
a nearly collapsed interval (θ_k → 0) from becoming free.
"""

from __future__ import annotations

import numpy as np

from .base import ContinuationStrategy, Margins, base_functionals, budget, curable_violations, number
from .smoothing import smoothed

__all__ = ["Penalty"]


class Penalty(ContinuationStrategy):
    """Smoothed-integral penalty with γ and ε continuation (Algorithm 4.1).

    Parameters
    ----------
    eps0, gamma0 : first ε and γ.   eps_min : last ε.
    gamma_max : give up (status infeasible) when γ would exceed this.
    max_outer : outer-step budget.
    """

    name = "penalty"

    def __init__(self, eps0=1e-1, gamma0=10.0, eps_min=1e-5, gamma_max=1e12, max_outer=30):
        self.eps0 = number("Penalty", "eps0", eps0, rule="give the first smoothing ε > 0, e.g. 0.1")
        self.gamma0 = number("Penalty", "gamma0", gamma0, rule="give the first penalty weight γ > 0, e.g. 10")
        self.eps_min = number("Penalty", "eps_min", eps_min, rule="give the last ε > 0, e.g. 1e-5")
        self.gamma_max = number("Penalty", "gamma_max", gamma_max, rule="give the largest γ > 0, e.g. 1e12")
        self.max_outer = budget("Penalty", max_outer)

    def functionals(self, layout):
        pb = layout.problem
        names = ("eps", "gamma", *[f"eta[{g.name}]" for g in pb.path])
        fs, J = base_functionals(layout, n_w=2 + len(pb.path), w_names=names)
        self._margins = Margins(pb, offset=2)
        penalty = 0
        for g, expr in zip(pb.path, self._margins.exprs(fs)):
            penalty = penalty + fs.integral(smoothed(expr, fs.w[0]), f"L_eps[{g.name}]", measure="s")
        fs.set_objective(J + fs.w[1] * penalty)
        return fs

    def warm(self):
        """Start at ε = 1e-3, γ = 1e3 (see Strategy.warm)."""
        return Penalty(eps0=min(self.eps0, 1e-3), gamma0=max(self.gamma0, 1e3), eps_min=self.eps_min,
                       gamma_max=self.gamma_max, max_outer=self.max_outer)

    def start(self, run) -> dict:
        return {"eps": self.eps0, "gamma": self.gamma0}

    def w(self, state):
        return np.concatenate([[state["eps"], state["gamma"]], self._margins.eta])

    def row(self, state, res):
        return {"eps": state["eps"], "gamma": state["gamma"], "margin": float(np.max(self._margins.eta, initial=0.0))}

    def refine(self, state) -> bool:
        if state["eps"] <= self.eps_min:
            return False
        state["eps"] /= 10.0
        return True

    def tighten(self, state, ver) -> bool:
        """γ ← 10γ (Algorithm 4.1), unless the only violations are terminal residuals
        (``base.curable_violations``): then the next step resumes the NLP with the same γ."""
        if curable_violations(ver, self._margins.names):
            state["gamma"] *= 10.0
        return state["gamma"] <= self.gamma_max
