"""Problem validation: every bad input names the field and the fix."""

import numpy as np
import pytest

import cpet
from cpet import Canonical, PathConstraint, Problem, ProblemError


def make(**kw):
    base = dict(
        states=["x1", "x2"],
        controls=["u"],
        dynamics=lambda t, x, u, p: [x[1], -x[1] + u[0]],
        x0=[0.0, -1.0],
        T=1.0,
        control_bounds=(-20, 20),
        running_cost=lambda t, x, u, p: x[0] ** 2 + u[0] ** 2,
    )
    base.update(kw)
    return Problem(**base)


def test_valid_problem_has_names_and_defaults():
    pb = make()
    assert pb.states == ("x1", "x2") and pb.controls == ("u",) and pb.n == 2 and pb.r == 1
    assert not pb.free_T and pb.T_bounds == (1.0, 1.0)
    np.testing.assert_array_equal(pb.control_bounds[0], [-20.0])


def test_counts_give_default_names():
    pb = make(states=2, controls=1)
    assert pb.states == ("x1", "x2") and pb.controls == ("u1",)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(x0=[0.0]), r"x0: has 1 entries, expected 2"),
        (dict(x0=[0.0, np.nan]), r"x0: contains NaN"),
        (dict(x0=[0.0, np.inf]), r"x0: contains NaN or inf"),
        (dict(T=0.0), r"T: got 0.0; the horizon must be a finite number > 0"),
        (dict(T=-1.0), r"T: got -1.0"),
        (dict(T=(2.0, 1.0)), r"T: free-horizon bounds \(2.0, 1.0\) must satisfy 0 < lower ≤ upper"),
        (dict(T=(1.0, 2.0), T_guess=3.0), r"T_guess: 3.0 lies outside the horizon bounds"),
        (dict(control_bounds=(1, -1)), r"control_bounds: lower > upper at entry 0 \(1.0 > -1.0\); swap them"),
        (dict(control_bounds=([-1, -1], [1, 1])), r"control_bounds lower: has 2 entries, expected 1"),
        (dict(control_bounds=(np.nan, 1)), r"control_bounds lower: contains NaN"),
        (dict(control_bounds=5), r"control_bounds: give a pair \(lower, upper\)"),
        (dict(states=["a", "a"]), r"states: names must be unique"),
        (dict(states="x"), r"states: got the string 'x'; give a list of names"),
        (dict(states=[]), r"states: a problem needs at least one state"),
        (dict(dynamics=lambda t, x, u, p: [x[1]]), r"dynamics: returned 1 value\(s\), expected 2"),
        (dict(dynamics=lambda t, x, u, p: [x[1], 1 / 0]), r"dynamics: calling it on numbers raised ZeroDivisionError"),
        (dict(dynamics=lambda t, x, u, p: [x[1], np.log(x[0])]), r"dynamics: returns NaN/inf at t=0, x0"),
        (dict(dynamics="f"), r"dynamics: must be a function"),
        (dict(terminal={"x3": 1.0}), r"terminal: 'x3' is not a state; states are \['x1', 'x2'\]"),
        (dict(terminal={"x1": np.nan}), r"terminal\['x1'\]: nan is not finite"),
        (dict(terminal=[1.0]), r"terminal: give a dict"),
        (dict(params=["k"], param_bounds=(0, 1), param_guess=[2.0]), r"param_guess: \[2.0\] lies outside param_bounds"),
        (dict(path=[PathConstraint("g", lambda t, x, u, p: [x[0], x[1]])]), r"path\[g\]: returned 2 value\(s\), expected 1"),
        (dict(path=[PathConstraint("g", lambda t, x, u, p: x[0]), PathConstraint("g", lambda t, x, u, p: x[1])]), r"path: the name 'g' is used twice"),
        (dict(path=["x1 < 1"]), r"path: entries must be PathConstraint objects"),
        (dict(running_cost=lambda t, x, u, p: x[5]), r"running_cost: calling it on numbers raised IndexError"),
    ],
)
def test_bad_input(kw, match):
    with pytest.raises(ProblemError, match=match):
        make(**kw)


def test_canonical_validation():
    with pytest.raises(ProblemError, match=r"canonical\[c\].kind: got 'ge'; use 'eq'"):
        Canonical("c", running=lambda t, x, u, p: x[0], kind="ge")
    with pytest.raises(ProblemError, match=r"canonical\[c\]: give a terminal part, a running part, or both"):
        Canonical("c")


def test_unknown_keyword_is_an_error():
    with pytest.raises(TypeError, match="unexpected keyword argument 'horizon'"):
        make(horizon=2.0)


def test_with_rejects_unknown_fields():
    pb = make()
    assert pb.with_(x0=[1.0, 0.0]).x0[0] == 1.0
    with pytest.raises(ProblemError, match=r"with_: unknown field\(s\) \['horizon'\]"):
        pb.with_(horizon=2.0)


def test_grid_validation():
    with pytest.raises(ProblemError, match=r"ControlGrid.p: got 0"):
        cpet.ControlGrid(p=0)
    with pytest.raises(ProblemError, match=r"ControlGrid.family: got 'cubic'"):
        cpet.ControlGrid(family="cubic")
    with pytest.raises(ProblemError, match=r"ControlGrid.steps: got -2"):
        cpet.ControlGrid(steps=-2)


def test_unknown_strategy_and_backend():
    pb = make()
    with pytest.raises(ProblemError, match=r"strategy: unknown strategy 'magic'; use one of"):
        cpet.solve(pb, strategy="magic")
    with pytest.raises(ProblemError, match=r"nlp: unknown backend 'snopt'; use one of \['ipopt', 'slsqp'\]"):
        cpet.solve(pb, nlp="snopt")


def test_direct_refuses_path_constraints():
    pb = make(path=[PathConstraint("g", lambda t, x, u, p: x[1] - 1)])
    with pytest.raises(ProblemError, match=r"'direct' ignores none of them"):
        cpet.solve(pb, strategy="direct")
