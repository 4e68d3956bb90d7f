"""The exact penalty method of Chapter 5: ε is a decision variable.

    J_δ(σ, θ, ε) = J(σ, θ) + ε^(−α) (Δ + Δ1) + δ ε^β        (5.29)
    Δ  = Σ_i ∫_0^1 max{0, ḡ_i(s) + η_i − ε^γ W_i}² ds        (5.30)
    Δ1 = ‖x(1) − x_f‖²  (terminal equalities)                 (5.32)

The gradient in ε, (5.39), and those in σ and θ, (5.37)-(5.38), are the
reverse-mode derivatives of the sweep (ε enters the graph as a decision
variable).  Algorithm 5.1: δ(1) = 10, ε(1) = 0.1, ε* = 1e-9 (ε's lower bound,
Remark 5.8); while the dense-grid feasibility check of Remark 5.7 (verify())
fails and δ < δ_max, δ ← 10δ (Step 3); past δ_max, ε restarts at 0.1ε and
δ ← 10δ (Step 5), until the outer budget runs out.

Choices, stated: the horizon condition t(1) = T, which the thesis puts in
Δ1, is linear in θ and is kept as the exact linear constraint Σθ/p = T
(penalizing it left t(1) − T ≈ 3e-6 on Example 5.1 even at δ = 1e12).
Terminal and canonical equalities are penalized in Δ1 as in the thesis
(``terminal="penalty"``) or kept as NLP constraints (``terminal="constraint"``).
η_i are the between-grid-point margins (``base.Margins``), zero unless verify()
finds a violation the RK grid missed.  Default exponents α = 2, β = 3 with the
thesis' γ = 3, W = 0.3 satisfy Theorem 5.3 (γ > α, 2γ − α − 1 > 0, β > 2).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..functionals import FunctionalSet
from ..errors import ProblemError
from .base import ContinuationStrategy, Margins, budget, number

__all__ = ["ExactPenalty"]


class ExactPenalty(ContinuationStrategy):
    """Exact penalty with ε as a decision variable (Algorithm 5.1).

    Parameters
    ----------
    delta0 : δ(1) = 10.   eps0 : ε(1) = 0.1.   eps_star : ε* = 1e-9 (lower bound of ε).
    alpha, beta, gamma : exponents; Theorem 5.3 needs γ > α, 2γ − α − 1 > 0, β > 2.
    W : the W_i ∈ (0, 1) (one number for all constraints).
    delta_max : 1e8 (Step 3).   max_outer : outer-step budget.
    terminal : "penalty" (Δ1, the thesis) or "constraint".
    """

    name = "exact-penalty"
    n_extra = 1

    def __init__(self, delta0=10.0, eps0=0.1, eps_star=1e-9, alpha=2.0, beta=3.0, gamma=3.0, W=0.3,
                 delta_max=1e8, max_outer=16, terminal="penalty"):
        own, any_ = "ExactPenalty", (lambda v: True)
        alpha, beta, gamma = (number(own, k, v, any_, "give a finite number")
                              for k, v in (("alpha", alpha), ("beta", beta), ("gamma", gamma)))
        if not (gamma > alpha and 2 * gamma - alpha - 1 > 0 and beta > 2):
            raise ProblemError(f"ExactPenalty: need γ > α, 2γ − α − 1 > 0 and β > 2 (Theorem 5.3); got α={alpha}, β={beta}, "
                               f"γ={gamma}; raise gamma above alpha (default α = 2, β = 3, γ = 3).")
        W = number(own, "W", W, lambda v: 0 < v < 1, "W must lie in (0, 1), e.g. 0.3")
        if terminal not in ("penalty", "constraint"):
            raise ProblemError(f"ExactPenalty.terminal: got {terminal!r}; use 'penalty' or 'constraint'.")
        self.delta0 = number(own, "delta0", delta0, rule="give the first penalty weight δ(1) > 0, e.g. 10")
        self.eps0 = number(own, "eps0", eps0, lambda v: 0 < v <= 1, "give the first ε(1) in (0, 1], e.g. 0.1")
        self.eps_star = number(own, "eps_star", eps_star, lambda v: 0 < v < 1, "give ε's lower bound ε* in (0, 1), e.g. 1e-9")
        self.alpha, self.beta, self.gamma, self.W = alpha, beta, gamma, W
        self.delta_max = number(own, "delta_max", delta_max, rule="give a number > 0, e.g. 1e8")
        self.max_outer, self.terminal = budget(own, max_outer), terminal

    def extra_bounds(self):
        return np.array([self.eps_star]), np.array([1.0]), np.array([self.eps0])

    def functionals(self, layout) -> FunctionalSet:
        pb = layout.problem
        fs = FunctionalSet(layout, n_w=1 + len(pb.path), w_names=("delta", *[f"eta[{g.name}]" for g in pb.path]))
        self._margins = Margins(pb, offset=1)
        J = fs.cost()
        eps, delta = fs.e[0], fs.w[0]
        Delta = 0
        for g, expr in zip(pb.path, self._margins.exprs(fs)):
            shifted = ca.fmax(0, expr - eps ** self.gamma * self.W)
            Delta = Delta + fs.integral(shifted ** 2, f"Delta[{g.name}]", measure="s")
        fs.add_standard_constraints()
        Delta1 = 0
        if self.terminal == "penalty":
            kept = []
            for out in fs.outputs:
                if out.lower == out.upper and out.name != "horizon":   # equalities go into Δ1 (5.32)
                    Delta1 = Delta1 + (out.expr - out.lower) ** 2
                else:
                    kept.append(out)
            fs.outputs = kept
        fs.set_objective(J + eps ** (-self.alpha) * (Delta + Delta1) + delta * eps ** self.beta)
        return fs

    def warm(self):
        """Start at ε(1) = 1e-3, δ(1) = 1e6 (see Strategy.warm)."""
        kw = self.settings()
        kw.update(eps0=min(self.eps0, 1e-3), delta0=max(self.delta0, 1e6))
        return ExactPenalty(**kw)

    def start(self, run) -> dict:
        self._eps_slice = run.layout.slices["extra"]
        return {"delta": self.delta0, "eps": self.eps0, "restart_eps": None}

    def w(self, state):
        return np.concatenate([[state["delta"]], self._margins.eta])

    def adjust_start(self, state, run, z):
        if state["restart_eps"] is not None:
            z = z.copy()
            z[self._eps_slice] = state["restart_eps"]
            state["restart_eps"] = None
        return z

    def row(self, state, res):
        state["eps"] = float(res.z[self._eps_slice][0])
        return {"delta": state["delta"], "eps": state["eps"], "margin": float(np.max(self._margins.eta, initial=0.0))}

    def refine(self, state) -> bool:
        return False          # Step 4: feasible, a local minimizer of P5(p); exit

    def tighten(self, state, ver) -> bool:
        if state["delta"] >= self.delta_max:        # Step 5
            state["restart_eps"] = max(0.1 * state["eps"], self.eps_star)
        state["delta"] *= 10.0                       # Step 3
        return True
