"""A catalogue of bad inputs over every public entry point (issue 10).

Each case asserts the exception type and a message that names the field and says
what to give instead.  Cases already in test_problem.py, test_discrete.py,
test_solution_io.py and test_sweep.py are not repeated here.  Infeasible problems:
status INFEASIBLE naming the constraint, within the outer budget, never a false success.
"""

from __future__ import annotations

import numpy as np
import pytest

import cpet
from cpet import (Canonical, ControlGrid, ExactPenalty, PathConstraint, Penalty, Problem, ProblemError, Solution,
                  SolutionFileError, Status, Transcription, solve)
from cpet.discrete import DiscreteProblem
from cpet.discrete import Transcription as DiscreteTranscription
from cpet.discrete import solve as dsolve
from cpet.examples import EXAMPLES, get
from cpet.sweep import sweep


def make(**kw):
    base = dict(states=["x1", "x2"], controls=["u"], dynamics=lambda t, x, u, p: [x[1], -x[1] + u[0]],
                x0=[0.0, -1.0], T=1.0, control_bounds=(-20, 20), running_cost=lambda t, x, u, p: x[0] ** 2 + u[0] ** 2)
    base.update(kw)
    return Problem(**base)


def discrete(**kw):
    base = dict(states=2, controls=1, dynamics=lambda k, x, xd, u, ud: [x[0] + u[0], x[1]], x0=[1.0, 2.0], M=5)
    return DiscreteProblem(**{**base, **kw})


# -- Problem: shapes, bounds, non-finite data, horizon, functions ---------------------------------------
PROBLEM_CASES = [
    ("x0-strings", dict(x0="ab"), r"x0: not numeric .*give 2 number\(s\)"),
    ("x0-none", dict(x0=None), r"x0: not numeric .*give 2 number\(s\)"),
    ("x0-too-long", dict(x0=[0.0, 1.0, 2.0]), r"x0: has 3 entries, expected 2"),
    ("x0-2d", dict(x0=[[0.0], [-1.0]]), r"x0: has shape \(2, 1\), expected a flat list of 2 number\(s\).*np\.ravel"),
    ("control-bounds-2d", dict(control_bounds=([[-1.0]], [[1.0]])), r"control_bounds lower: has shape \(1, 1\), expected a flat list of 1"),
    ("x0-minus-inf", dict(x0=[-np.inf, 0.0]), r"x0: contains NaN or inf .*use finite numbers"),
    ("T-nan", dict(T=np.nan), r"T: got nan; the horizon must be a finite number > 0"),
    ("T-inf", dict(T=np.inf), r"T: got inf; the horizon must be a finite number > 0"),
    ("T-three-bounds", dict(T=(1.0, 2.0, 3.0)), r"T \(free horizon bounds\): has 3 entries, expected 2"),
    ("free-T-lower-zero", dict(T=(0.0, 2.0)), r"T: free-horizon bounds \(0.0, 2.0\) must satisfy 0 < lower ≤ upper"),
    ("free-T-negative", dict(T=(-1.0, -0.5)), r"T: free-horizon bounds \(-1.0, -0.5\) must satisfy 0 < lower"),
    ("free-T-nan", dict(T=(np.nan, 2.0)), r"T \(free horizon bounds\): contains NaN or inf .*use finite numbers"),
    ("T-guess-nan", dict(T=(1.0, 2.0), T_guess=np.nan), r"T_guess: nan lies outside the horizon bounds \(1.0, 2.0\)"),
    ("control-upper-nan", dict(control_bounds=(0, np.nan)), r"control_bounds upper: contains NaN .*finite numbers or ±inf"),
    ("control-bounds-triple", dict(control_bounds=(0, 1, 2)), r"control_bounds: give a pair \(lower, upper\)"),
    ("control-bounds-inverted-inf", dict(control_bounds=(np.inf, -np.inf)), r"control_bounds: lower > upper at entry 0 .*swap them"),
    ("param-bounds-size", dict(params=["k"], param_bounds=([0, 0], [1, 1])), r"param_bounds lower: has 2 entries, expected 1"),
    ("param-bounds-inverted", dict(params=["k"], param_bounds=(1, 0)), r"param_bounds: lower > upper at entry 0 \(1.0 > 0.0\); swap them"),
    ("param-guess-nan", dict(params=["k"], param_bounds=(0, 1), param_guess=[np.nan]), r"param_guess: contains NaN or inf"),
    ("param-guess-size", dict(params=["k"], param_bounds=(0, 1), param_guess=[0.5, 0.5]), r"param_guess: has 2 entries, expected 1"),
    ("states-negative-count", dict(states=-1), r"states: got -1; give a count ≥ 0 or a list of names"),
    ("states-bool", dict(states=True), r"states: got True; give a count ≥ 0 or a list of names"),
    ("controls-duplicate", dict(controls=["u", "u"]), r"controls: names must be unique"),
    ("states-not-strings", dict(states=[1, 2]), r"states: every name must be a non-empty string"),
    ("params-empty-name", dict(params=[""], param_bounds=(0, 1)), r"params: every name must be a non-empty string"),
    ("name-not-a-string", dict(name=3), r"name: got 3; give the problem a non-empty string name"),
    ("dynamics-nan-at-x0", dict(dynamics=lambda t, x, u, p: [x[1], np.sqrt(x[1])]), r"dynamics: returns NaN/inf at t=0, x0.*\['x2'\]"),
    ("dynamics-returns-string", dict(dynamics=lambda t, x, u, p: ["a", x[0]]), r"dynamics: returned a non-numeric value"),
    ("dynamics-returns-none", dict(dynamics=lambda t, x, u, p: None), r"dynamics: returned a non-numeric value"),
    ("dynamics-too-many", dict(dynamics=lambda t, x, u, p: [x[0], x[1], u[0]]), r"dynamics: returned 3 value\(s\), expected 2. Return a list"),
    ("dynamics-wrong-arity", dict(dynamics=lambda t, x, u: [x[0], x[1]]), r"dynamics: calling it on numbers raised TypeError.*It must accept"),
    ("dynamics-raises-on-symbols", dict(dynamics=lambda t, x, u, p: [x[1], x[0] if x[0] >= 0 else -x[0]]),
     r"dynamics: calling it on symbols raised .*numpy-style operations"),
    ("running-cost-two-values", dict(running_cost=lambda t, x, u, p: [x[0], x[1]]), r"running_cost: returned 2 value\(s\), expected 1"),
    ("terminal-cost-nan", dict(terminal_cost=lambda T, x, p: np.log(x[0])), r"terminal_cost: returns NaN/inf at the initial point"),
    ("terminal-cost-not-callable", dict(terminal_cost=3.0), r"terminal_cost: must be a function, got float"),
    ("terminal-cost-wrong-arity", dict(terminal_cost=lambda t, x, u, p: x[0]), r"terminal_cost: calling it on numbers raised TypeError"),
    ("canonical-wrong-size", dict(canonical=[Canonical("c", terminal=lambda T, x, p: [x[0], x[1]])]),
     r"canonical\[c\].terminal: returned 2 value\(s\), expected 1"),
    ("canonical-running-raises", dict(canonical=[Canonical("c", running=lambda t, x, u, p: x[7])]),
     r"canonical\[c\].running: calling it on numbers raised IndexError"),
    ("canonical-not-an-object", dict(canonical=["c"]), r"canonical: entries must be Canonical objects, got str"),
    ("path-nan-at-x0", dict(path=[PathConstraint("g", lambda t, x, u, p: np.log(x[0]))]), r"path\[g\]: returns NaN/inf at the initial point"),
    ("path-not-callable", dict(path=[PathConstraint("g", 3)]), r"path\[g\]: must be a function, got int"),
    ("path-empty-output", dict(path=[PathConstraint("g", lambda t, x, u, p: [])]), r"path\[g\]: returned 0 value\(s\), expected 1"),
    ("terminal-not-a-number", dict(terminal={"x1": "a"}), r"terminal\['x1'\]: got 'a'; give the target value of x1 as a number"),
    ("terminal-inf", dict(terminal={"x1": np.inf}), r"terminal\['x1'\]: inf is not finite"),
]


@pytest.mark.parametrize("kw, match", [c[1:] for c in PROBLEM_CASES], ids=[c[0] for c in PROBLEM_CASES])
def test_problem(kw, match):
    with pytest.raises(ProblemError, match=match):
        make(**kw)


# -- ControlGrid ----------------------------------------------------------------------------------------------
GRID_CASES = [
    ("p-float", dict(p=2.5), r"ControlGrid.p: got 2.5; the number of intervals must be an integer ≥ 1"),
    ("p-negative", dict(p=-3), r"ControlGrid.p: got -3"),
    ("p-bool", dict(p=True), r"ControlGrid.p: got True"),
    ("steps-float", dict(steps=2.0), r"ControlGrid.steps: got 2.0; give an integer ≥ 1"),
    ("scheme-unknown", dict(scheme="rk99"), r"scheme: unknown Runge–Kutta scheme 'rk99'; use one of \[.*'rk4'\]"),
    ("time-scaling-string", dict(time_scaling="yes"), r"ControlGrid.time_scaling: got 'yes'; give True .* or False"),
]


@pytest.mark.parametrize("kw, match", [c[1:] for c in GRID_CASES], ids=[c[0] for c in GRID_CASES])
def test_control_grid(kw, match):
    with pytest.raises(ProblemError, match=match):
        ControlGrid(**kw)


def test_control_grid_unknown_keyword():
    with pytest.raises(TypeError, match="unexpected keyword argument 'intervals'"):
        ControlGrid(intervals=3)


# -- solve() ------------------------------------------------------------------------------------------------------
SMALL = ControlGrid(p=2, steps=4, time_scaling=False)
SOLVE_CASES = [
    ("tol-string", dict(tol="a"), r"tol: got 'a'; give a positive feasibility tolerance"),
    ("tol-zero", dict(tol=0.0), r"tol: got 0.0; give a positive feasibility tolerance"),
    ("tol-inf", dict(tol=np.inf), r"tol: got inf"),
    ("verify-points-zero", dict(verify_points=0), r"verify_points: got 0; give an integer ≥ 1"),
    ("verify-points-float", dict(verify_points=1e4), r"verify_points: got 10000.0; give an integer ≥ 1"),
    ("callback-not-callable", dict(callback=3), r"callback: got int; give a function of one outer-step row"),
    ("guess-wrong-length", dict(guess=[1.0, 2.0, 3.0]), r"guess: cannot be used .*give a number, 1 control value\(s\)"),
    ("guess-not-numeric", dict(guess="a"), r"guess: cannot be used \(ValueError"),
    ("guess-nan", dict(guess=np.nan), r"guess: the initial control contains NaN or inf"),
    ("guess-function-wrong-size", dict(guess=lambda t: [t, t]), r"guess: cannot be used .*a function u\(t\) returning 1 value"),
    ("guess-vector-nan", dict(guess=np.array([0.0, np.nan])), r"guess: the decision vector contains NaN or inf"),
    ("grid-dict", dict(grid={"p": 3}), r"grid: expected a ControlGrid, got dict"),
    ("strategy-number", dict(strategy=3), r"strategy: 3 is not a strategy; give a name such as 'direct'"),
    ("strategy-unknown-case", dict(strategy="Exact_Penalty"), r"strategy: unknown strategy 'Exact_Penalty'; use one of"),
    ("nlp-number", dict(nlp=3), r"nlp: 3 is not a backend; use 'slsqp' or 'ipopt'"),
]


@pytest.mark.parametrize("kw, match", [c[1:] for c in SOLVE_CASES], ids=[c[0] for c in SOLVE_CASES])
def test_solve(kw, match):
    kw = {"grid": SMALL, **kw}
    with pytest.raises(ProblemError, match=match):
        solve(make(), **kw)


def test_solve_not_a_problem_and_unknown_keyword():
    with pytest.raises(ProblemError, match=r"problem: expected a cpet Problem, got str"):
        solve("lq")
    with pytest.raises(TypeError, match="unexpected keyword argument 'max_iter'"):
        solve(make(), SMALL, max_iter=3)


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
    with pytest.raises(ProblemError, match=match):
        cls(**kw)


@pytest.mark.parametrize("cls", [ExactPenalty, Penalty, Transcription, DiscreteTranscription])
def test_strategy_unknown_keyword(cls):
    with pytest.raises(TypeError, match="unexpected keyword argument 'epsilon'"):
        cls(epsilon=0.1)


# -- examples -------------------------------------------------------------------------------------------------------
def test_example_names():
    with pytest.raises(ProblemError, match=r"example: no example called 'Crane'; known examples: .*crane"):
        get("Crane")
    with pytest.raises(ProblemError, match=r"example: no example called 3"):
        get(3)


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_every_example_factory_rejects_unknown_keywords(name):
    with pytest.raises(ProblemError, match=rf"{name}: unknown argument\(s\) \['horizon'\]; it takes \["):
        EXAMPLES[name].problem(horizon=3.0)


def test_example_factory_passes_bad_values_to_validation():
    with pytest.raises(ProblemError, match=r"T: got -1.0; the horizon must be a finite number > 0"):
        get("lq").problem(T=-1)
    with pytest.raises(ProblemError, match=r"x0: has 1 entries, expected 2"):
        get("lq").problem(x0=[1.0])


@pytest.mark.parametrize("kw, match", [
    (dict(horizon=3), r"lq: unknown argument\(s\) \['horizon'\]"),
    (dict(p=0), r"ControlGrid.p: got 0"),
    (dict(strategy="magic"), r"strategy: unknown strategy 'magic'"),
    (dict(nlp="snopt"), r"nlp: unknown backend 'snopt'"),
], ids=["unknown-keyword", "p-zero", "strategy", "nlp"])
def test_example_reproduce(kw, match):
    with pytest.raises(ProblemError, match=match):
        get("lq").reproduce(**kw)


def test_runner_example_reproduce_rejects_unknown_keywords():
    with pytest.raises(ProblemError, match=r"logistics: unknown argument\(s\) \['bogus'\]; it takes \["):
        get("logistics").reproduce(bogus=1)


# -- sweep (caught before any cluster starts) ---------------------------------------------------------------------
@pytest.mark.parametrize("solve_kwargs, match", [
    ({"strategy": "magic"}, r"solve_kwargs\['strategy'\]: unknown strategy 'magic'; use one of"),
    ({"nlp": "snopt"}, r"solve_kwargs\['nlp'\]: unknown backend 'snopt'; use one of \['ipopt', 'slsqp'\]"),
    ({"tol": -1.0}, r"solve_kwargs\['tol'\]: got -1.0; give a positive feasibility tolerance"),
    ({"verify_points": 0}, r"solve_kwargs\['verify_points'\]: got 0; give an integer ≥ 1"),
    ({"grid": {"p": 3}}, r"solve_kwargs\['grid'\]: expected a ControlGrid, got dict"),
], ids=["strategy", "nlp", "tol", "verify-points", "grid"])
def test_sweep_solve_kwargs(tmp_path, solve_kwargs, match):
    with pytest.raises(ProblemError, match=match):
        sweep("lq", {"T": [1.0]}, out=tmp_path, solve_kwargs=solve_kwargs)


def test_sweep_bad_values_and_keywords(tmp_path):
    with pytest.raises(ValueError, match=r"grid\['T'\]: nan is not finite; give finite numbers"):
        sweep("lq", {"T": [np.nan]}, out=tmp_path)
    with pytest.raises(ProblemError, match=r"factory: expected an example name, an Example or a callable"):
        sweep(42, {"T": [1.0]}, out=tmp_path)
    with pytest.raises(TypeError, match="unexpected keyword argument 'processes'"):
        sweep("lq", {"T": [1.0]}, out=tmp_path, processes=2)


# -- verify() on a decision vector of the wrong size ------------------------------------------------------------------
@pytest.mark.parametrize("z, match", [
    (np.zeros(3), r"z: has length 3, expected length 8 \(the layout of this problem and grid: sigma 4, theta 4\); give Solution\.z"),
    (np.zeros(9), r"z: has length 9, expected length 8"),
    (np.zeros((2, 4)), r"z: has shape \(2, 4\), expected length 8"),
    (["a"] * 8, r"z: not numeric .*give the decision vector of 8 numbers"),
], ids=["short", "long", "2d", "strings"])
def test_verify_wrong_z(z, match):
    from cpet.verify import verify

    pb = make()
    with pytest.raises(ProblemError, match=match):
        verify(pb, ControlGrid(p=4).layout(pb), z)
    assert verify(pb, ControlGrid(p=4).layout(pb), np.full(8, 1.0))["ok"]   # the right length still works


# -- discrete problems ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kw, match", [
    (dict(hx=5), r"hx: got 5; the state delay must be an integer with 0 ≤ hx < M = 5"),
    (dict(hu=-1), r"hu: got -1; the control delay must be an integer with 0 ≤ hu < M = 5"),
    (dict(hx=True), r"hx: got True"),
    (dict(M=-2), r"M: got -2; the number of steps must be an integer ≥ 1"),
    (dict(x0=[1.0, np.inf]), r"x0: contains NaN or inf"),
    (dict(control_bounds=(0, np.nan)), r"control_bounds upper: contains NaN"),
    (dict(dynamics=lambda k, x, xd, u, ud: [x[5], x[0]]), r"dynamics: calling it on numbers raised IndexError"),
    (dict(terminal_cost=lambda x: [x[0], x[1]]), r"terminal_cost: returned 2 value\(s\), expected 1"),
    (dict(states=0), r"states/controls: a discrete problem needs at least one state and one control"),
    (dict(name=3), r"name: got 3; give the problem a non-empty string name"),
    (dict(name=""), r"name: got ''; give the problem a non-empty string name"),
    (dict(x0=[[1.0, 2.0]]), r"x0: has shape \(1, 2\), expected a flat list of 2 number\(s\)"),
], ids=["hx-equals-M", "hu-negative", "hx-bool", "M-negative", "x0-inf", "bounds-nan", "dynamics-raises",
        "terminal-cost-size", "no-states", "name-int", "name-empty", "x0-2d"])
def test_discrete_problem(kw, match):
    with pytest.raises(ProblemError, match=match):
        discrete(**kw)


def test_discrete_solve_and_keywords():
    with pytest.raises(ProblemError, match=r"strategy: 'magic' is not a discrete strategy; use 'transcription'"):
        dsolve(discrete(), strategy="magic")
    with pytest.raises(ProblemError, match=r"nlp: unknown backend 'magic'"):
        dsolve(discrete(), nlp="magic")
    with pytest.raises(ProblemError, match=r"tol: got 0; give a positive feasibility tolerance"):
        dsolve(discrete(), tol=0)
    with pytest.raises(ProblemError, match=r"Transcription.factor: got 1.0; give a number > 1"):
        DiscreteTranscription(factor=1.0)
    with pytest.raises(TypeError, match="unexpected keyword argument 'delay'"):
        discrete(delay=1)
    with pytest.raises(ProblemError, match=r"with_: unknown field\(s\) \['delay'\]"):
        discrete().with_(delay=1)


# -- solution files ---------------------------------------------------------------------------------------------------
def test_solution_file_errors(tmp_path):
    with pytest.raises(SolutionFileError, match=r"cannot read \(Is a directory\)"):
        Solution.load(tmp_path)
    with pytest.raises(SolutionFileError, match=r"not a cpet solution file \(no 'format': 'cpet-solution'\)"):
        Solution.from_dict([1])
    big = tmp_path / "big.json"
    big.write_text("1" * 5000)   # beyond Python's int digit limit: a ValueError inside json
    with pytest.raises(SolutionFileError, match="not valid JSON, the file is damaged or truncated"):
        Solution.load(big)
    with pytest.raises(SolutionFileError, match=r"format version None, this cpet reads version 1; re-solve"):
        Solution.from_dict({"format": "cpet-solution"})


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
    v = sol.violation["ahead"]["max"]
    assert v >= LEAST - 1e-9                         # nothing can do better than the bound by hand
    assert f"violated by {v:.3g}" in sol.message       # the message reports the violation of the returned iterate
    assert sol.violation["below"]["max"] <= -4 + 1e-6  # the other constraint holds (x ≤ t ≤ 1)


STRATEGIES = [Penalty(max_outer=BUDGET), ExactPenalty(max_outer=BUDGET), Transcription(max_outer=BUDGET)]


@pytest.mark.parametrize("strategy", STRATEGIES, ids=lambda s: s.name)
def test_infeasible_strategies_reach_the_least_violation(strategy):
    """Every continuous-constraint strategy ends INFEASIBLE at the least violation 1.5 (by hand), names it and
    where it occurs, within the budget; the returned iterate is the least violation reached in the outer record."""
    sol = solve(unreachable(), ControlGrid(p=4), strategy=strategy)
    _check_infeasible(sol)
    assert sol.violation["ahead"]["max"] <= LEAST + 1e-6   # verify(): dense grid, DOP853 rtol 1e-10
    assert "(the least violation reached)" in sol.message
    assert f"at t = {sol.violation['ahead']['t']:.6g}" in sol.message
    assert sol.violation["ahead"]["max"] <= min(row["violation"] for row in sol.outer) + 1e-9


def test_infeasible_transcription_solves_a_least_violation_phase():
    """SLSQP stalls at the guess u = 0 (violation 2.5, 'Positive directional derivative'); after two failed
    solves that do not cut the violation the strategy minimizes the violation alone and stops there."""
    sol = solve(unreachable(), ControlGrid(p=4), strategy=Transcription(max_outer=BUDGET))
    actions = [row["action"] for row in sol.outer]
    assert actions[-1] == "least-violation" and actions.count("least-violation") == 1
    assert sol.outer[0]["violation"] > LEAST + 0.5 >= sol.outer[-1]["violation"]


class _Stalling:
    """An SLSQP that returns its starting point as 'failed' for the first ``n`` solves (a stalled NLP)."""

    name = "slsqp"

    def __init__(self, n):
        from cpet.nlp.slsqp import SLSQP

        self.n, self.inner = n, SLSQP()

    def solve(self, nlp):
        from cpet.nlp.base import NLPResult

        if self.n > 0:
            self.n -= 1
            F = nlp.evaluator.values(nlp.z0, nlp.w)
            return NLPResult(np.array(nlp.z0), float(F[0]), False, "failed", "stalled (test)", 0, 0, 0)
        return self.inner.solve(nlp)


@pytest.mark.parametrize("c", [0.5, 0.9])
def test_least_violation_phase_restores_a_feasible_problem(c):
    """A feasible problem (x ≥ c·t, met by u ≡ c) on which the NLP stalls twice at the violated guess u = 0:
    the least-violation phase cuts the violation (to ~1e-4 for c = 0.9: the squared violation is flat near
    zero), the continuation goes on from that point and succeeds; it is not reported infeasible."""
    pb = Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [u[0]], x0=[0.0], T=1.0, control_bounds=(-1, 1),
                 running_cost=lambda t, x, u, p: u[0] ** 2, path=[PathConstraint("ahead", lambda t, x, u, p: c * t - x[0])])
    sol = solve(pb, ControlGrid(p=4), strategy=Transcription(max_outer=10), nlp=_Stalling(2))
    actions = [row["action"] for row in sol.outer]
    assert actions[:3] == ["violated", "violated", "least-violation"], actions
    assert sol.outer[2]["violation"] <= 0.1 * c
    assert sol.success and sol.status is Status.SUCCESS, sol.message
    assert sol.violation["ahead"]["max"] <= 1e-6
    assert sol.cost == pytest.approx(c ** 2, rel=1e-2)   # u ≡ c is optimal: ∫ u² = c²
