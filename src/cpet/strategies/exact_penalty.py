"""The exact penalty method of Chapter 5: ε is a decision variable.

    J_δ(σ, θ, ε) = J(σ, θ) + ε^(−α) (Δ + Δ1) + δ ε^β        (5.29)
    Δ  = Σ_i ∫_0^1 max{0, ḡ_i(s) + η_i − ε^γ W_i}² ds        (5.30)
    Δ1 = ‖x(1) − x_f‖²  (terminal equalities)                 (5.32)

The gradient in ε, (5.39), and those in σ and θ, (5.37)-(5.38), are the
reverse-mode derivatives of the sweep (ε enters the graph as a decision
variable).  Two outer loops (``rule``), both from δ(1) = 10, ε(1) = 0.1 with
ε ≥ ε* = 1e-9 (Remark 5.8):

* ``rule="printed"``: Algorithm 5.1 as the thesis prints it (``exact_penalty_printed``):
  δ ← 10δ while ε(k),* > ε* and δ < δ_max (Step 3), whatever verify() finds; then the
  feasibility check of Step 4 (verify(), Remark 5.7) exits, or Step 5 checks α, β, γ against
  Theorem 5.3 (``step5="check"``) or lowers α to the measured rates (``step5="rates"``),
  δ ← 10δ, ε restarts at 0.1ε.
* ``rule="verified"`` (the default): cpet's early stop, not the printed Step 3.  verify() judges
  every outer step (``continuation.ContinuationStrategy``) and the loop exits at the first
  step found feasible (Step 4 applied after every solve); a violated step raises δ ← 10δ;
  past δ_max, ε restarts at 0.1ε and δ ← 10δ (Step 5 without the exponent adjustment).

Both raise margins η and apply the defect correction (``defect``) where verify() finds a
violation that no penalty parameter can reach.

Recorded numbers per outer step: ``delta``, ``eps`` (the ε the NLP reached), ``margin``, and
with ``rule="printed"`` ``alpha``.

Choices, stated: the horizon condition t(1) = T, which the thesis puts in
Δ1, is linear in θ and is kept as the exact linear constraint Σθ/p = T
(penalizing it left t(1) − T ≈ 3e-6 on Example 5.1 even at δ = 1e12).
Terminal and canonical equalities are penalized in Δ1 as in the thesis
(``terminal="penalty"``) or kept as NLP constraints (``terminal="constraint"``).
η_i are the between-grid-point margins (``margins.Margins``), zero unless verify()
finds a violation the RK grid missed.  Default exponents α = 2, β = 3 with the
thesis' γ = 3, W = 0.3 satisfy Theorem 5.3 (γ > α, 2γ − α − 1 > 0, β > 2).

ε's bounds: the thesis takes ε ∈ [0, ∞) ((5.26), Problem P5δ(p)) and, in computation,
ε ≥ ε* (Remark 5.8: ε^(−α) must stay finite).  cpet also bounds ε above by 1, its own
choice: the theory concerns ε → 0 from ε(1) = 0.1; for ε < 1 the weight ε^(−α) of the
violation is above 1 and the slack ε^γ W_i below W_i < 1, whereas ε > 1 would discount the
violation and widen every constraint by more than W_i.  So ε ∈ [ε*, 1].
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from ..control_constraints import impose
from ..errors import OptionsError
from ..functionals import FunctionalSet
from .base import budget, number
from .continuation import ContinuationStrategy
from .exact_penalty_printed import run_printed
from .margins import Margins

__all__ = ["ExactPenalty"]

TERMINAL_MODES = ("penalty", "constraint")
RULES = ("verified", "printed")
STEP5 = ("check", "rates")


@dataclass(frozen=True)
class ExactPenalty(ContinuationStrategy):
    """Exact penalty with ε as a decision variable (Algorithm 5.1; module docstring).

    Parameters
    ----------
    delta0 : δ(1) = 10.   eps0 : ε(1) = 0.1.   eps_star : ε* = 1e-9 (lower bound of ε; ε ≤ 1).
    alpha, beta, gamma : exponents; Theorem 5.3 needs γ > α, 2γ − α − 1 > 0, β > 2.
    W : the W_i ∈ (0, 1) (one number for all constraints).
    delta_max : 1e8 (Step 3).   max_outer : outer-step budget.
    terminal : "penalty" (Δ1, the thesis) or "constraint".
    rule : "verified" (cpet's early stop at the first verified-feasible step, the default) or
        "printed" (Algorithm 5.1 as printed: Steps 3 and 5).
    step5 : with rule="printed": "check" (Theorem 5.3's exponent conditions, enforced here; α, β, γ
        unchanged, the default) or "rates" (α lowered to the violation's measured rate);
        ``exact_penalty_printed``.
    """

    name = "exact-penalty"
    n_extra = 1
    delta0: float = 10.0
    eps0: float = 0.1
    eps_star: float = 1e-9
    alpha: float = 2.0
    beta: float = 3.0
    gamma: float = 3.0
    W: float = 0.3
    delta_max: float = 1e8
    max_outer: int = 16
    terminal: str = "penalty"
    rule: str = "verified"
    step5: str = "check"

    def __post_init__(self):
        own, any_ = "ExactPenalty", (lambda v: True)
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 - frozen dataclass
        for k in ("alpha", "beta", "gamma"):
            set_(k, number(own, k, getattr(self, k), any_, "give a finite number"))
        a, b, g = self.alpha, self.beta, self.gamma
        if not (g > a and 2 * g - a - 1 > 0 and b > 2):
            raise OptionsError(f"ExactPenalty: need γ > α, 2γ − α − 1 > 0 and β > 2 (Theorem 5.3); got α={a}, β={b}, "
                               f"γ={g}; raise gamma above alpha (default α = 2, β = 3, γ = 3).")
        set_("W", number(own, "W", self.W, lambda v: 0 < v < 1, "W must lie in (0, 1), e.g. 0.3"))
        if self.terminal not in TERMINAL_MODES:
            raise OptionsError(f"ExactPenalty.terminal: got {self.terminal!r}; use 'penalty' or 'constraint'.")
        if self.rule not in RULES:
            raise OptionsError(f"ExactPenalty.rule: got {self.rule!r}; use 'verified' (stop at the first verified-"
                               f"feasible step) or 'printed' (Algorithm 5.1 as printed).")
        if self.step5 not in STEP5:
            raise OptionsError(f"ExactPenalty.step5: got {self.step5!r}; use 'check' (keep α, β, γ) or 'rates' "
                               f"(lower α to the measured rates of Theorem 5.3).")
        set_("delta0", number(own, "delta0", self.delta0, rule="give the first penalty weight δ(1) > 0, e.g. 10"))
        set_("eps0", number(own, "eps0", self.eps0, lambda v: 0 < v <= 1, "give the first ε(1) in (0, 1], e.g. 0.1"))
        set_("eps_star", number(own, "eps_star", self.eps_star, lambda v: 0 < v < 1,
                                "give ε's lower bound ε* in (0, 1), e.g. 1e-9"))
        set_("delta_max", number(own, "delta_max", self.delta_max, rule="give a number > 0, e.g. 1e8"))
        set_("max_outer", budget(own, self.max_outer))

    def extra_bounds(self):
        return np.array([self.eps_star]), np.array([1.0]), np.array([self.eps0])

    def functionals(self, layout) -> FunctionalSet:
        pb = layout.problem
        printed = self.rule == "printed"     # α is a number w of the NLP: Step 5 adjusts it
        names = ("delta", *[f"eta[{g.name}]" for g in pb.path], *(("alpha",) if printed else ()))
        fs = FunctionalSet(layout, n_w=len(names), w_names=names)
        J = fs.cost()
        eps, delta = fs.e[0], fs.w[0]
        alpha = fs.w[len(names) - 1] if printed else self.alpha
        Delta = 0
        for _, g, expr in impose(fs, Margins.exprs(fs, self.margin_offset(pb))):
            shifted = ca.fmax(0, expr - eps ** self.gamma * self.W)
            Delta = Delta + fs.integral(shifted ** 2, f"Delta[{g.name}]", measure="s")
        fs.add_standard_constraints()
        Delta1 = 0
        if self.terminal == "penalty":
            kept = []
            for out in fs.outputs:
                if out.lower == out.upper and out.name not in fs.time_rows:   # equalities go into Δ1 (5.32)
                    Delta1 = Delta1 + (out.expr - out.lower) ** 2
                else:
                    kept.append(out)
            fs.outputs = kept
        fs.set_objective(J + eps ** (-alpha) * (Delta + Delta1) + delta * eps ** self.beta)
        return fs

    def warm(self):
        """Start at ε(1) = 1e-3, δ(1) = 1e6 (see Strategy.warm)."""
        return replace(self, eps0=min(self.eps0, 1e-3), delta0=max(self.delta0, 1e6))

    def run(self, ctx):
        """The outer loop of ``rule`` (module docstring)."""
        if self.rule == "printed":
            return run_printed(self, ctx)
        return super().run(ctx)

    def margin_offset(self, problem) -> int:
        return 1

    def parameters(self, ctx) -> dict:
        return {"delta": self.delta0, "eps": self.eps0, "restart_eps": None,
                "eps_slice": ctx.layout.slices["extra"]}

    def w(self, state):
        return np.concatenate([[state.params["delta"]], state.margins.eta])

    def adjust_start(self, state, z):
        if state.params["restart_eps"] is not None:
            z = z.copy()
            z[state.params["eps_slice"]] = state.params["restart_eps"]
            state.params["restart_eps"] = None
        return z

    def values(self, state, res):
        state.params["eps"] = float(res.z[state.params["eps_slice"]][0])
        return {"delta": state.params["delta"], "eps": state.params["eps"], "margin": state.margins.largest}

    def refine(self, state) -> bool:
        return False          # verified feasible: exit (the early stop; the printed Step 4 comes after Step 3)

    def tighten(self, state, ver) -> bool:
        if state.params["delta"] >= self.delta_max:        # past δ_max: ε restarts at 0.1ε (Step 5's restart)
            state.params["restart_eps"] = max(0.1 * state.params["eps"], self.eps_star)
        state.params["delta"] *= 10.0                       # violated: δ ← 10δ
        return True
