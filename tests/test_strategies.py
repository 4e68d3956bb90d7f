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
