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
