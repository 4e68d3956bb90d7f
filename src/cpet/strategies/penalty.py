"""The Chapter 4 penalty scheme, Algorithm 4.1.

    minimize  J + γ Σ_i ∫_0^1 L_ε(g_i + η_i) ds      (4.23)

with only terminal equalities (and canonical constraints) kept as
constraints.  γ ← 10γ until verify() finds every constraint met; then
ε ← ε/10, until ε ≤ eps_min.  η_i are the between-grid-point margins
(``margins.Margins``).  Recorded numbers per outer step: ``eps``, ``gamma``, ``margin``.

Choice, stated: the integral is taken in scaled time s, as the exact
penalty's Δ (5.30) is.  Without time scaling ds = dt/T, so this is (4.23)
with γ rescaled by 1/T; with time scaling it keeps a constraint violated on
a nearly collapsed interval (θ_k → 0) from becoming free.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..control_constraints import impose
from .base import budget, number
from .continuation import ContinuationStrategy, curable_violations
from .direct import base_functionals
from .margins import Margins
from .smoothing import smoothed

__all__ = ["Penalty"]


@dataclass(frozen=True)
class Penalty(ContinuationStrategy):
    """Smoothed-integral penalty with γ and ε continuation (Algorithm 4.1).

    Parameters
    ----------
    eps0, gamma0 : first ε and γ.   eps_min : last ε.
    gamma_max : give up (status infeasible) when γ would exceed this.
    max_outer : outer-step budget.
    """

    name = "penalty"
    eps0: float = 1e-1
    gamma0: float = 10.0
    eps_min: float = 1e-5
    gamma_max: float = 1e12
    max_outer: int = 30

    def __post_init__(self):
        own = "Penalty"
        object.__setattr__(self, "eps0", number(own, "eps0", self.eps0, rule="give the first smoothing ε > 0, e.g. 0.1"))
        object.__setattr__(self, "gamma0", number(own, "gamma0", self.gamma0, rule="give the first penalty weight γ > 0, e.g. 10"))
        object.__setattr__(self, "eps_min", number(own, "eps_min", self.eps_min, rule="give the last ε > 0, e.g. 1e-5"))
        object.__setattr__(self, "gamma_max", number(own, "gamma_max", self.gamma_max, rule="give the largest γ > 0, e.g. 1e12"))
        object.__setattr__(self, "max_outer", budget(own, self.max_outer))

    def functionals(self, layout):
        pb = layout.problem
        names = ("eps", "gamma", *[f"eta[{g.name}]" for g in pb.path])
        fs, J = base_functionals(layout, n_w=2 + len(pb.path), w_names=names)
        penalty = 0
        for _, g, expr in impose(fs, Margins.exprs(fs, self.margin_offset(pb))):
            penalty = penalty + fs.integral(smoothed(expr, fs.w[0]), f"L_eps[{g.name}]", measure="s")
        fs.set_objective(J + fs.w[1] * penalty)
        return fs

    def warm(self):
        """Start at ε = 1e-3, γ = 1e3 (see Strategy.warm)."""
        return replace(self, eps0=min(self.eps0, 1e-3), gamma0=max(self.gamma0, 1e3))

    def margin_offset(self, problem) -> int:
        return 2

    def parameters(self, ctx) -> dict:
        return {"eps": self.eps0, "gamma": self.gamma0}

    def w(self, state):
        return np.concatenate([[state.params["eps"], state.params["gamma"]], state.margins.eta])

    def values(self, state, res):
        return {"eps": state.params["eps"], "gamma": state.params["gamma"], "margin": state.margins.largest}

    def refine(self, state) -> bool:
        if state.params["eps"] <= self.eps_min:
            return False
        state.params["eps"] /= 10.0
        return True

    def tighten(self, state, ver) -> bool:
        """γ ← 10γ (Algorithm 4.1), unless the only violations are terminal residuals
        (``continuation.curable_violations``): then the next step resumes the NLP with the same γ."""
        if curable_violations(ver, state.margins.names):
            state.params["gamma"] *= 10.0
        return state.params["gamma"] <= self.gamma_max
