"""The continuous-constraint strategies: on the thesis examples, their settings, infeasible problems.

Published numbers are from ../shared/reference/problems.md: thesis values and
independent CasADi + IPOPT optima with 20 (teo, crane) or 10 (rayleigh) equal
intervals.  A value may beat the thesis; it may not miss the bound.
"""

import numpy as np
import pytest

import cpet
from cpet import ControlGrid, OptionsError
from cpet.examples import get
from cpet.reproduce import reproduce
from cpet.strategies import STRATEGIES as REGISTRY

# bounds at the thesis' p with time scaling on
BOUNDS = {"teo": 0.17270, "crane": 5.2550e-3, "rayleigh": 45.8048}
STRATEGIES = [name for name in REGISTRY if name != "direct"]   # the strategies for continuous constraints
# pointwise: one NLP row per RK stage point (1601 on teo), SLSQP's time-scaled cold start alone took 96 s under load
FAST = [pytest.param(s, marks=pytest.mark.slow) if s == "pointwise" else s for s in STRATEGIES]


def run(name, strategy):
    rec, sol = reproduce(get(name), strategy=strategy)
    return sol


@pytest.mark.parametrize("strategy", FAST)
def test_teo_every_strategy(strategy):
    sol = run("teo", strategy)
    assert sol.success, sol.message
    assert sol.max_violation <= 1e-6               # verify(): dense grid, DOP853 rtol 1e-10
    assert sol.cost <= BOUNDS["teo"]               # equal-interval optimum 0.172700 (independent)


CRANE_POINTWISE = ("pointwise on the crane: 4 constraints × 1601 stage points = 6404 SLSQP rows; one time-scaled cold "
                   "start did not finish in 900 s under load (docs/strategies.md)")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["crane", "rayleigh"])
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_crane_and_rayleigh_every_strategy(name, strategy):
    if (name, strategy) == ("crane", "pointwise"):
        pytest.skip(CRANE_POINTWISE)
    sol = run(name, strategy)
    assert sol.success, sol.message
    assert sol.max_violation <= 1e-6
    assert sol.terminal_error <= 1e-6
    assert sol.cost <= BOUNDS[name] * (1 + 1e-9)


def test_infeasible_problem_is_reported_not_solved():
    """No control with |u| ≤ 1 keeps x ≥ 2 from x(0) = 0: status infeasible, naming the constraint."""
    pb = cpet.Problem(
        states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [u[0]], x0=[0.0], T=1.0,
        control_bounds=(-1, 1), running_cost=lambda t, x, u, p: u[0] ** 2,
        path=[cpet.PathConstraint("x_above_2", lambda t, x, u, p: 2.0 - x[0])],
    )
    sol = cpet.solve(pb, ControlGrid(p=4), strategy=cpet.Penalty(max_outer=4))
    assert not sol.success and sol.status is cpet.Status.INFEASIBLE
    assert "x_above_2" in sol.message


def _verification(T=1.0, terminal=None, constraints=None):
    from cpet.verification import ConstraintCheck, Verification

    return Verification(ok=True, T=T, terminal_errors=terminal or {}, max_violation=0.0,
                        constraints={n: ConstraintCheck(m, t) for n, (m, t) in (constraints or {}).items()})


def test_transcription_keeps_gamma_for_a_violation_that_is_the_terminal_residual():
    """Crane: x4(1) = 2.5 is the target and the bound; x4_upper's violation at t = T equal to
    the terminal residual x4(T) − 2.5 is not cured by a smaller γ, so only other violations tighten."""
    from cpet.strategies.continuation import ContinuationState
    from cpet.strategies.margins import Margins

    tr = cpet.Transcription()
    names = ["x4_upper", "x4_lower", "x5_upper", "x5_lower"]
    state = ContinuationState({"eps": 1e-4, "gammas": np.full(4, 2.5e-5)}, Margins.of(get("crane").problem(), 5),
                              np.zeros(0), np.zeros(0))
    cons = {n: (-1.0, 0.0) for n in names}
    cons["x4_upper"] = (2e-6, 1.0)
    assert tr.tighten(state, _verification(terminal={"x4": 2e-6, "x5": -1e-7}, constraints=cons))
    assert np.all(state.params["gammas"] == 2.5e-5)               # only the terminal residual: γ kept
    cons["x5_lower"] = (3e-6, 0.4)                                # an interior violation: its γ tightens
    cons["x4_upper"] = (5e-6, 1.0)                                # larger than the residual: tightens too
    tr.tighten(state, _verification(terminal={"x4": 2e-6, "x5": -1e-7}, constraints=cons))
    assert state.params["gammas"].tolist() == [2.5e-6, 2.5e-5, 2.5e-5, 2.5e-6]


def test_a_margin_wider_than_its_gap_is_lowered_once():
    """Margins.relax: η = 0.01 with a verified slack of 0.004 (> η/4 and > 10 tol) is lowered by 0.9 × 0.004,
    once; a slack below η/4 or a margin of zero is left alone (numbers worked by hand)."""
    from types import SimpleNamespace

    from cpet.strategies.margins import Margins

    m = Margins.of(get("crane").problem(), offset=5)
    m.eta[:] = [0.01, 0.0, 0.01, 0.01]
    ctx = SimpleNamespace(tol=1e-6)
    ver = _verification(constraints={"x4_upper": (-0.004, 0.0), "x4_lower": (-0.5, 0.0), "x5_upper": (-0.001, 0.0),
                                     "x5_lower": (1e-7, 0.0)})
    assert m.relax(ctx, ver)
    assert m.eta.tolist() == pytest.approx([0.01 - 0.0036, 0.0, 0.01, 0.01])
    assert not m.relax(ctx, ver)                                  # once per constraint


@pytest.mark.parametrize("strategy", ["transcription", "exact-penalty"])
def test_terminal_defect_of_a_coarse_rk_grid_is_corrected(strategy):
    """z' = x⁴, z(2) = 2/5 with one RK4 step per interval: the grid's z(2) misses the true one by ~6.5e-5
    (Simpson's error, tests/test_maxmin.py::quartic_tube), far above tol.  The continuation shifts the NLP's
    target by the defect, so the re-simulated (DOP853) z(2) meets 2/5 to 1e-6."""
    from cpet import PathConstraint, Problem

    pb = Problem(states=["x", "z"], controls=["u"], dynamics=lambda t, x, u, p: [u[0], x[0] ** 4], x0=[0.0, 0.0], T=2.0,
                 control_bounds=(-1.0, 1.0), terminal={"x": 1.0, "z": 0.4},
                 running_cost=lambda t, x, u, p: u[0] ** 2,
                 path=[PathConstraint("x_max", lambda t, x, u, p: x[0] - 10.0)], name="quartic")
    sol = cpet.solve(pb, ControlGrid(p=4, steps=1, time_scaling=False), strategy, guess=0.4)
    assert sol.success, sol.message
    assert abs(sol.verification.terminal_errors["z"]) <= 1e-6
    assert abs(sol.x[1, -1] - 0.4) > 1e-5                       # the RK grid's own z(2) was moved off 2/5


# -- settings and infeasible problems ------------------------------------------------------------------
from cpet import ExactPenalty, PathConstraint, Penalty, Problem, Status, Transcription, solve  # noqa: E402
from cpet.discrete import Transcription as DiscreteTranscription  # noqa: E402


# -- strategies ---------------------------------------------------------------------------------------------------
STRATEGY_CASES = [
    ("ep-gamma-equals-alpha", ExactPenalty, dict(gamma=2.0, alpha=2.0), r"ExactPenalty: need γ > α.*raise gamma above alpha"),
    ("ep-gamma-below-alpha", ExactPenalty, dict(gamma=1.5), r"ExactPenalty: need γ > α.*got α=2.0, β=3.0, γ=1.5"),
    ("ep-beta", ExactPenalty, dict(beta=2.0), r"ExactPenalty: need .*β > 2"),
    ("ep-alpha-string", ExactPenalty, dict(alpha="two"), r"ExactPenalty.alpha: got 'two'; give a finite number"),
    ("ep-W", ExactPenalty, dict(W=1.5), r"ExactPenalty.W: got 1.5; W must lie in \(0, 1\)"),
    ("ep-terminal", ExactPenalty, dict(terminal="soft"), r"ExactPenalty.terminal: got 'soft'; use 'penalty' or 'constraint'"),
    ("ep-eps0-negative", ExactPenalty, dict(eps0=-0.1), r"ExactPenalty.eps0: got -0.1; give the first ε\(1\) in \(0, 1\]"),
    ("ep-eps0-above-1", ExactPenalty, dict(eps0=2.0), r"ExactPenalty.eps0: got 2.0"),
    ("ep-eps-star-zero", ExactPenalty, dict(eps_star=0.0), r"ExactPenalty.eps_star: got 0.0; give ε's lower bound"),
    ("ep-delta0-nan", ExactPenalty, dict(delta0=np.nan), r"ExactPenalty.delta0: got nan; give the first penalty weight"),
    ("ep-max-outer-zero", ExactPenalty, dict(max_outer=0), r"ExactPenalty.max_outer: got 0; give an integer ≥ 1"),
    ("penalty-eps0", Penalty, dict(eps0=-1), r"Penalty.eps0: got -1; give the first smoothing ε > 0"),
    ("penalty-gamma0", Penalty, dict(gamma0=0), r"Penalty.gamma0: got 0; give the first penalty weight γ > 0"),
    ("penalty-eps-min-string", Penalty, dict(eps_min="small"), r"Penalty.eps_min: got 'small'; give the last ε > 0"),
    ("penalty-gamma-max-inf", Penalty, dict(gamma_max=np.inf), r"Penalty.gamma_max: got inf"),
    ("penalty-max-outer-float", Penalty, dict(max_outer=2.5), r"Penalty.max_outer: got 2.5; give an integer ≥ 1"),
    ("transcription-eps0", Transcription, dict(eps0=0), r"Transcription.eps0: got 0; give the first smoothing ε > 0"),
    ("transcription-gamma-factor", Transcription, dict(gamma_factor=-1), r"Transcription.gamma_factor: got -1; give γ/ε > 0"),
    ("transcription-gamma-min", Transcription, dict(gamma_min=-1e-3), r"Transcription.gamma_min: got -0.001; give a number ≥ 0"),
    ("transcription-max-outer", Transcription, dict(max_outer=-1), r"Transcription.max_outer: got -1"),
]


@pytest.mark.parametrize("cls, kw, match", [c[1:] for c in STRATEGY_CASES], ids=[c[0] for c in STRATEGY_CASES])
def test_strategy_parameters(cls, kw, match):
    with pytest.raises(OptionsError, match=match):
        cls(**kw)


@pytest.mark.parametrize("cls", [*REGISTRY.values(), DiscreteTranscription], ids=lambda c: c.__qualname__)
def test_strategy_unknown_keyword(cls):
    with pytest.raises(TypeError, match="unexpected keyword argument 'epsilon'"):
        cls(epsilon=0.1)




# -- infeasible problems: status INFEASIBLE naming the constraint, within the budget ------------------------------------
def unreachable() -> Problem:
    """ẋ = u, |u| ≤ 1, x(0) = 0, so x(t) ≤ t: 'ahead' (x ≥ t + 1.5) is violated by at least 1.5 at every
    t, by exactly 1.5 for u ≡ 1 (by hand); 'below' (x ≤ 5) always holds, by at least 4."""
    return Problem(
        states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [u[0]], x0=[0.0], T=1.0, control_bounds=(-1, 1),
        running_cost=lambda t, x, u, p: u[0] ** 2,
        path=[PathConstraint("ahead", lambda t, x, u, p: t + 1.5 - x[0]), PathConstraint("below", lambda t, x, u, p: x[0] - 5.0)],
        name="unreachable",
    )


LEAST = 1.5   # min over controls of max_t (t + 1.5 − x(t)), by hand (x(t) ≤ t)
BUDGET = 4


def _check_infeasible(sol):
    assert sol.status is Status.INFEASIBLE and not sol.success
    assert "ahead still violated by" in sol.message and "below" not in sol.message
    assert 1 <= len(sol.outer) <= BUDGET
    v = sol.verification.constraints["ahead"].max
    assert v >= LEAST - 1e-9                         # nothing can do better than the bound by hand
    assert f"violated by {v:.3g}" in sol.message       # the message reports the violation of the returned iterate
    assert sol.verification.constraints["below"].max <= -4 + 1e-6  # the other constraint holds (x ≤ t ≤ 1)


STRATEGIES = [Penalty(max_outer=BUDGET), ExactPenalty(max_outer=BUDGET), Transcription(max_outer=BUDGET)]


@pytest.mark.parametrize("strategy", STRATEGIES, ids=lambda s: s.name)
def test_infeasible_strategies_reach_the_least_violation(strategy):
    """Every continuous-constraint strategy ends INFEASIBLE at the least violation 1.5 (by hand), names it and
    where it occurs, within the budget; the returned iterate is the least violation reached in the outer record."""
    sol = solve(unreachable(), ControlGrid(p=4), strategy=strategy, starts="single")
    _check_infeasible(sol)
    assert sol.verification.constraints["ahead"].max <= LEAST + 1e-6   # verify(): dense grid, DOP853 rtol 1e-10
    phased = any(step.action is not None and step.action.value == "least-violation" for step in sol.outer)
    assert ("the least violation reached: a least-violation phase converged" in sol.message
            or (not phased and "not a proven minimum" in sol.message)), sol.message
    assert f"at t = {sol.verification.constraints['ahead'].t:.6g}" in sol.message
    assert sol.verification.constraints["ahead"].max <= min(step.violation for step in sol.outer) + 1e-9


def test_infeasible_transcription_solves_a_least_violation_phase():
    """SLSQP stalls at the guess u = 0 (violation 2.5, 'Positive directional derivative'); after two failed
    solves that do not cut the violation the strategy minimizes the violation alone and stops there."""
    sol = solve(unreachable(), ControlGrid(p=4), strategy=Transcription(max_outer=BUDGET), starts="single")
    assert "the least violation reached: a least-violation phase converged" in sol.message
    actions = [step.action.value for step in sol.outer]
    assert actions[-1] == "least-violation" and actions.count("least-violation") == 1
    assert sol.outer[0].violation > LEAST + 0.5 >= sol.outer[-1].violation


class _Stalling(cpet.NLPBackend):
    """An SLSQP that returns its starting point as 'failed' for the first ``n`` solves (a stalled NLP)."""

    name = "slsqp"

    def __init__(self, n):
        from cpet.nlp.slsqp import SLSQP

        self.n, self.inner = n, SLSQP()

    def solve(self, nlp, callback=None):
        from cpet.nlp.base import NLPResult

        if self.n > 0:
            self.n -= 1
            F = nlp.values(nlp.z0)
            return NLPResult(np.array(nlp.z0), float(F[0]), cpet.NLPStatus.FAILED, "stalled (test)", 0, 0, 0)
        return self.inner.solve(nlp)


@pytest.mark.parametrize("c", [0.5, 0.9])
def test_least_violation_phase_restores_a_feasible_problem(c):
    """A feasible problem (x ≥ c·t, met by u ≡ c) on which the NLP stalls twice at the violated guess u = 0:
    the least-violation phase cuts the violation (to ~1e-4 for c = 0.9: the squared violation is flat near
    zero), the continuation goes on from that point and succeeds; it is not reported infeasible."""
    pb = Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [u[0]], x0=[0.0], T=1.0, control_bounds=(-1, 1),
                 running_cost=lambda t, x, u, p: u[0] ** 2, path=[PathConstraint("ahead", lambda t, x, u, p: c * t - x[0])])
    sol = solve(pb, ControlGrid(p=4), strategy=Transcription(max_outer=10), nlp=_Stalling(2), starts="single")
    actions = [step.action.value for step in sol.outer]
    assert actions[:3] == ["violated", "violated", "least-violation"], actions
    assert sol.outer[2].violation <= 0.1 * c
    assert sol.success and sol.status is Status.SUCCESS, sol.message
    assert sol.verification.constraints["ahead"].max <= 1e-6
    assert sol.cost == pytest.approx(c ** 2, rel=1e-2)   # u ≡ c is optimal: ∫ u² = c²


class _NeverConverged(cpet.NLPBackend):
    """SLSQP whose every solve is reported as stopped early with ``status`` (a solver that reaches the
    optimum but never meets its own tolerance: IPOPT at δ = 1e9 on bryson-denham)."""

    name = "slsqp"

    def __init__(self, status=cpet.NLPStatus.MAX_ITER, exact_hessian=False):
        from cpet.nlp.slsqp import SLSQP

        self.inner, self.status, self.exact_hessian, self.caps = SLSQP(), status, exact_hessian, []

    def solve(self, nlp, callback=None):
        from dataclasses import replace

        self.caps.append(nlp.maxiter)
        return replace(self.inner.solve(nlp), status=self.status, message=f"{self.status.value} (test)",
                       exact_hessian=self.exact_hessian)


class _PatientExactPenalty(ExactPenalty):
    max_retries = 5


@pytest.mark.parametrize("strategy", [cpet.Pointwise(max_retries=5), _PatientExactPenalty()], ids=["pointwise", "exact-penalty"])
def test_a_resume_without_progress_is_not_resumed_again(strategy):
    """x' = u, x ≥ t/2, min ∫(u − 1)² + 1: u ≡ 1 is optimal, away from the constraint; every solve 'stops
    early'.  Resumes go on only while they move the objective (``strategies.base.stalled_resume``):
    the loop ends FEASIBLE at the first resume that returns the same objective, well before
    max_retries = 5 resumes."""
    pb = Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [u[0]], x0=[0.0], T=1.0, control_bounds=(-1, 1),
                 running_cost=lambda t, x, u, p: (u[0] - 1) ** 2 + 1,
                 path=[PathConstraint("ahead", lambda t, x, u, p: 0.5 * t - x[0])])
    sol = solve(pb, ControlGrid(p=4, time_scaling=False), strategy=strategy, nlp=_NeverConverged(), starts="single")
    actions = [step.action.value for step in sol.outer]
    assert set(actions) == {"retry"} and 2 <= len(actions) <= 3, actions
    assert sol.outer[-1].objective == pytest.approx(sol.outer[-2].objective, rel=1e-9)
    assert sol.status is Status.FEASIBLE and ("did not converge" in sol.message or "iteration limit" in sol.message)
    assert sol.cost == pytest.approx(1.0, rel=1e-6)   # ∫ (0 + 1) dt = 1 at u ≡ 1, by hand


@pytest.mark.parametrize("strategy", [cpet.Pointwise(max_retries=5), _PatientExactPenalty()], ids=["pointwise", "exact-penalty"])
@pytest.mark.parametrize("exact_hessian", [True, False])
def test_a_newton_solve_stopped_at_the_acceptable_level_is_resumed_on_a_capped_budget(strategy, exact_hessian):
    """The problem above with every solve 'converged to the acceptable tolerance only' (IPOPT's
    Solved_To_Acceptable_Level): after Newton steps on the exact Hessian the resume gets
    ACCEPTABLE_RESUME_MAXITER iterations, a quasi-Newton solve's resume the backend's own limit
    (``strategies.base.resume_maxiter``); either ends FEASIBLE at the resume that made no progress."""
    from cpet.strategies.base import ACCEPTABLE_RESUME_MAXITER

    pb = Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [u[0]], x0=[0.0], T=1.0, control_bounds=(-1, 1),
                 running_cost=lambda t, x, u, p: (u[0] - 1) ** 2 + 1,
                 path=[PathConstraint("ahead", lambda t, x, u, p: 0.5 * t - x[0])])
    backend_ = _NeverConverged(cpet.NLPStatus.ACCEPTABLE, exact_hessian)
    sol = solve(pb, ControlGrid(p=4, time_scaling=False), strategy=strategy, nlp=backend_, starts="single")
    actions = [step.action.value for step in sol.outer]
    assert set(actions) == {"retry"} and 2 <= len(actions) <= 3, actions
    cap = ACCEPTABLE_RESUME_MAXITER if exact_hessian else None
    assert backend_.caps == [None] + [cap] * (len(actions) - 1)
    assert sol.status is Status.FEASIBLE and "acceptable tolerance" in sol.message, sol.message
    assert sol.cost == pytest.approx(1.0, rel=1e-6)   # by hand, as above


def test_stalled_resume_compares_objective_and_violation():
    """The rule itself: unchanged objective (1e-9 relative) and violation not lowered by 1 %: stalled."""
    from cpet.nlp.base import NLPResult
    from cpet.strategies.base import stalled_resume

    class V:
        def __init__(self, v):
            self.max_violation = v

    res = NLPResult(np.zeros(1), 4.0224921825, cpet.NLPStatus.MAX_ITER, "", 1000, 1000, 1000)
    assert not stalled_resume(None, res, V(9.3e-7))                      # nothing resumed
    assert stalled_resume((4.0224921825 + 4e-12, 9.35e-7), res, V(9.345e-7))
    assert not stalled_resume((4.0225, 9.35e-7), res, V(9.35e-7))        # the objective moved
    assert not stalled_resume((4.0224921825, 9.35e-7), res, V(5e-7))     # the violation fell
