"""Constraint transcription (the MISER method the thesis builds on; (2.8)-(2.12), (4.21)).

Each continuous constraint g_i ≤ 0 becomes the canonical constraint

    −γ_i + ∫_0^1 L_ε(g_i + η_i) ds ≤ 0 ,

with the local smoothing L_ε.  The outer loop adjusts γ (feasibility: γ ← γ/10
while verify() finds the constraint violated) and ε (accuracy: once verify()
finds every constraint met, ε ← ε/10 and γ restarts at γ_factor·ε), as in
Algorithm 2.1 for the discrete case.  η_i are the between-grid-point margins
(see ``margins.Margins``; zero unless verify() finds a violation the grid missed).
The integral is in scaled time s (as Δ of (5.30)), so a nearly collapsed
interval cannot hide a violation.  Recorded numbers per outer step: ``eps``,
``gamma`` (the smallest γ_i), ``margin`` (the largest η_i).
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

__all__ = ["Transcription"]


@dataclass(frozen=True)
class Transcription(ContinuationStrategy):
    """Constraint transcription with the ε (accuracy) and γ (feasibility) continuation.

    Parameters
    ----------
    eps0 : first ε.   eps_min : stop after a verified solution at ε ≤ eps_min.
    gamma_factor : γ = gamma_factor·ε at each new ε (0.25 as in (2.9)).
    gamma_min : give up (status infeasible) when γ falls below this.
    max_outer : outer-step budget.
    """

    name = "transcription"
    eps0: float = 1e-2
    eps_min: float = 1e-5
    gamma_factor: float = 0.25
    gamma_min: float = 1e-14
    max_outer: int = 30

    def __post_init__(self):
        own = "Transcription"
        object.__setattr__(self, "eps0", number(own, "eps0", self.eps0, rule="give the first smoothing ε > 0, e.g. 1e-2"))
        object.__setattr__(self, "eps_min", number(own, "eps_min", self.eps_min, rule="give the last ε > 0, e.g. 1e-5"))
        object.__setattr__(self, "gamma_factor", number(own, "gamma_factor", self.gamma_factor,
                                                        rule="give γ/ε > 0, e.g. 0.25 as in (2.9)"))
        object.__setattr__(self, "gamma_min", number(own, "gamma_min", self.gamma_min, lambda v: v >= 0,
                                                     "give a number ≥ 0, e.g. 1e-14"))
        object.__setattr__(self, "max_outer", budget(own, self.max_outer))

    def functionals(self, layout):
        pb = layout.problem
        k = len(pb.path)
        names = ("eps", *[f"gamma[{g.name}]" for g in pb.path], *[f"eta[{g.name}]" for g in pb.path])
        fs, J = base_functionals(layout, n_w=1 + 2 * k, w_names=names)
        fs.set_objective(J)
        for i, g, expr in impose(fs, Margins.exprs(fs, self.margin_offset(pb))):
            q = fs.integral(smoothed(expr, fs.w[0]), f"L_eps[{g.name}]", measure="s")
            fs.add(f"transcribed[{g.name}]", q - fs.w[1 + i], -np.inf, 0.0)
        return fs

    def warm(self):
        """Start at ε = 1e-4 (see Strategy.warm)."""
        return replace(self, eps0=min(self.eps0, 1e-4))

    def margin_offset(self, problem) -> int:
        return 1 + len(problem.path)

    def parameters(self, ctx) -> dict:
        return {"eps": self.eps0, "gammas": np.full(len(ctx.problem.path), self.gamma_factor * self.eps0)}

    def w(self, state):
        return np.concatenate([[state.params["eps"]], state.params["gammas"], state.margins.eta])

    def values(self, state, res):
        return {"eps": state.params["eps"], "gamma": float(np.min(state.params["gammas"])),
                "margin": state.margins.largest}

    def refine(self, state) -> bool:
        if state.params["eps"] <= self.eps_min:
            return False
        state.params["eps"] /= 10.0
        state.params["gammas"] = np.full_like(state.params["gammas"], self.gamma_factor * state.params["eps"])
        return True

    def tighten(self, state, ver) -> bool:
        """γ_i ← γ_i/10 for the constraints verify() found violated, except a violation γ cannot cure.

        When a terminal target sits on a state bound (crane: x4(1) = 2.5 with x4 ≤ 2.5), the
        bound's worst violation is at t = T and equals the terminal residual x4(T) − 2.5 of an
        NLP stopped before its equality constraints converged.  A smaller γ cannot reduce it (it
        only forces the state off the bound *before* T and makes the NLP harder: on the
        time-scaled crane γ fell to 2.5e-14 and the cost rose from 5.15e-3 to 7.8e-3).  Such a
        constraint keeps its γ; when no violated constraint is left (only terminal residuals),
        no γ changes and the next outer step resumes the NLP from the current iterate.
        """
        violated = curable_violations(ver, state.margins.names)
        state.params["gammas"][violated] /= 10.0
        return bool(np.min(state.params["gammas"]) >= self.gamma_min)
