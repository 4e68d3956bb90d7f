"""Constraint transcription (the MISER method the thesis builds on; (2.8)-(2.12), (4.21)).

Each continuous constraint g_i ≤ 0 becomes the canonical constraint

    −γ_i + ∫_0^1 L_ε(g_i + η_i) ds ≤ 0 ,

with the local smoothing L_ε.  The outer loop adjusts γ (feasibility: γ ← γ/10
while verify() finds the constraint violated) and ε (accuracy: once verify()
finds every constraint met, ε ← ε/10 and γ restarts at γ_factor·ε), as in
Algorithm 2.1 for the discrete case.  η_i are the between-grid-point margins
(see ``base.Margins``; zero unless verify() finds a violation the grid missed).
The integral is in scaled time s (as Δ of (5.30)), so a nearly collapsed
interval cannot hide a violation.
"""

from __future__ import annotations

import numpy as np

from .base import ContinuationStrategy, Margins, base_functionals, budget, curable_violations, number
from .smoothing import smoothed

__all__ = ["Transcription"]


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

    def __init__(self, eps0=1e-2, eps_min=1e-5, gamma_factor=0.25, gamma_min=1e-14, max_outer=30):
        self.eps0 = number("Transcription", "eps0", eps0, rule="give the first smoothing ε > 0, e.g. 1e-2")
        self.eps_min = number("Transcription", "eps_min", eps_min, rule="give the last ε > 0, e.g. 1e-5")
        self.gamma_factor = number("Transcription", "gamma_factor", gamma_factor, rule="give γ/ε > 0, e.g. 0.25 as in (2.9)")
        self.gamma_min = number("Transcription", "gamma_min", gamma_min, lambda v: v >= 0, "give a number ≥ 0, e.g. 1e-14")
        self.max_outer = budget("Transcription", max_outer)

    def functionals(self, layout):
        pb = layout.problem
        k = len(pb.path)
        names = ("eps", *[f"gamma[{g.name}]" for g in pb.path], *[f"eta[{g.name}]" for g in pb.path])
        fs, J = base_functionals(layout, n_w=1 + 2 * k, w_names=names)
        fs.set_objective(J)
        self._margins = Margins(pb, offset=1 + k)
        for i, (g, expr) in enumerate(zip(pb.path, self._margins.exprs(fs))):
            q = fs.integral(smoothed(expr, fs.w[0]), f"L_eps[{g.name}]", measure="s")
            fs.add(f"transcribed[{g.name}]", q - fs.w[1 + i], -np.inf, 0.0)
        return fs

    def warm(self):
        """Start at ε = 1e-4 (see Strategy.warm)."""
        return Transcription(eps0=min(self.eps0, 1e-4), eps_min=self.eps_min, gamma_factor=self.gamma_factor,
                             gamma_min=self.gamma_min, max_outer=self.max_outer)

    def start(self, run) -> dict:
        return {"eps": self.eps0, "gammas": np.full(len(run.problem.path), self.gamma_factor * self.eps0)}

    def w(self, state):
        return np.concatenate([[state["eps"]], state["gammas"], self._margins.eta])

    def row(self, state, res):
        return {"eps": state["eps"], "gamma": float(np.min(state["gammas"])), "margin": float(np.max(self._margins.eta))}

    def refine(self, state) -> bool:
        if state["eps"] <= self.eps_min:
            return False
        state["eps"] /= 10.0
        state["gammas"] = np.full_like(state["gammas"], self.gamma_factor * state["eps"])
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
        violated = curable_violations(ver, self._margins.names)
        state["gammas"][violated] /= 10.0
        return bool(np.min(state["gammas"]) >= self.gamma_min)
