"""The three continuous-constraint strategies on the thesis examples (issue 3).

Published numbers are from ../shared/reference/problems.md: thesis values and
independent CasADi + IPOPT optima with 20 (teo, crane) or 10 (rayleigh) equal
intervals.  A value may beat the thesis; it may not miss the bound.
"""

import pytest

import cpet
from cpet import ControlGrid
from cpet.examples import get

# issue 3: bounds at the thesis' p with time scaling on
BOUNDS = {"teo": 0.17270, "crane": 5.2550e-3, "rayleigh": 45.8048}
STRATEGIES = ["transcription", "penalty", "exact-penalty"]


def run(name, strategy):
    rec, sol = get(name).reproduce(strategy=strategy)
    return sol


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_teo_every_strategy(strategy):
    sol = run("teo", strategy)
    assert sol.success, sol.message
    assert sol.max_violation <= 1e-6               # verify(): dense grid, DOP853 rtol 1e-10
    assert sol.cost <= BOUNDS["teo"]               # equal-interval optimum 0.172700 (independent)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["crane", "rayleigh"])
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_crane_and_rayleigh_every_strategy(name, strategy):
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


def test_transcription_keeps_gamma_for_a_violation_that_is_the_terminal_residual():
    """Crane: x4(1) = 2.5 is the target and the bound; x4_upper's violation at t = T equal to
    the terminal residual x4(T) − 2.5 is not cured by a smaller γ, so only other violations tighten."""
    import numpy as np

    from cpet.strategies.base import Margins

    tr = cpet.Transcription()
    tr._margins = Margins(get("crane").problem(), offset=5)
    names = ["x4_upper", "x4_lower", "x5_upper", "x5_lower"]
    state = {"eps": 1e-4, "gammas": np.full(4, 2.5e-5)}
    ver = {"T": 1.0, "terminal_errors": {"x4": 2e-6, "x5": -1e-7},
           "constraints": {n: {"max": -1.0, "t": 0.0} for n in names}}
    ver["constraints"]["x4_upper"] = {"max": 2e-6, "t": 1.0}
    assert tr.tighten(state, ver)
    assert np.all(state["gammas"] == 2.5e-5)                      # only the terminal residual: γ kept
    ver["constraints"]["x5_lower"] = {"max": 3e-6, "t": 0.4}      # an interior violation: its γ tightens
    ver["constraints"]["x4_upper"] = {"max": 5e-6, "t": 1.0}      # larger than the residual: tightens too
    tr.tighten(state, ver)
    assert state["gammas"].tolist() == [2.5e-6, 2.5e-5, 2.5e-5, 2.5e-6]


def test_a_margin_wider_than_its_gap_is_lowered_once():
    """Margins.relax: η = 0.01 with a verified slack of 0.004 (> η/4 and > 10 tol) is lowered by 0.9 × 0.004,
    once; a slack below η/4 or a margin of zero is left alone (numbers worked by hand)."""
    from types import SimpleNamespace

    from cpet.strategies.base import Margins

    m = Margins(get("crane").problem(), offset=5)
    m.eta[:] = [0.01, 0.0, 0.01, 0.01]
    run = SimpleNamespace(tol=1e-6)
    ver = {"constraints": {"x4_upper": {"max": -0.004}, "x4_lower": {"max": -0.5},
                           "x5_upper": {"max": -0.001}, "x5_lower": {"max": 1e-7}}}
    assert m.relax(run, ver)
    assert m.eta.tolist() == pytest.approx([0.01 - 0.0036, 0.0, 0.01, 0.01])
    assert not m.relax(run, ver)                                  # once per constraint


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
    assert abs(sol.verification["terminal_errors"]["z"]) <= 1e-6
    assert abs(sol.x[1, -1] - 0.4) > 1e-5                       # the RK grid's own z(2) was moved off 2/5
