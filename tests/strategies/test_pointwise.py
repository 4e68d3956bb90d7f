"""The pointwise strategy: g + η ≤ 0 at every RK stage point, margins raised where verify() finds a
violation between points.

References: Bryson–Denham's equal-interval optimum at P = 20 from CasADi + IPOPT collocation
(Radau degree 3, mesh converged to 1e-7, re-simulated; benchmarks/results/zoo_reference.json,
an independent solver), its continuous optimum J* = 4/(9l) = 4 (closed form, zoo/analytic.py);
Example 5.1 (teo) on 20 equal intervals: J = 0.172700 by CasADi + IPOPT
(../shared/reference/problems.md).
"""

import json
import pathlib

import numpy as np
import pytest

import cpet
from cpet import ControlGrid, OptionsError, Pointwise, Status, zoo
from cpet.evaluate import Evaluator
from cpet.examples.teo import teo
from cpet.guess import initial_z
from cpet.records import Action

REFERENCE = pathlib.Path(__file__).resolve().parents[2] / "benchmarks" / "results" / "zoo_reference.json"


def bryson_denham_reference() -> float:
    return json.loads(REFERENCE.read_text())["problems"]["bryson-denham"]["resimulated_cost"]


@pytest.mark.parametrize("nlp", ["slsqp", "ipopt"])
def test_bryson_denham_reaches_the_collocation_optimum_and_verifies(nlp):
    """The same NLP family as the reference on 20 equal intervals.  2e-5 relative: verify() accepts
    x ≤ l + 1e-6 (tol) and dJ*/dl = −36, up to 3.6e-5 absolute below the reference (as in tests/zoo)."""
    sol = cpet.solve(zoo.get("bryson-denham").problem(), ControlGrid(p=20, time_scaling=False),
                     strategy="pointwise", nlp=nlp, starts="single")
    assert sol.success, sol.message
    assert sol.max_violation <= 1e-6 and sol.terminal_error <= 1e-6
    assert sol.cost == pytest.approx(bryson_denham_reference(), rel=2e-5)   # 4.0225025 (CasADi + IPOPT)
    assert sol.cost >= 4.0 - 1e-6                                          # the continuous optimum 4/(9l)


def test_time_scaled_cold_start_verifies():
    """Time scaling, one cold start on 10 intervals (a local optimum of the time-scaled NLP): verified,
    never below the continuous optimum 4/(9l) = 4 (closed form)."""
    sol = cpet.solve(zoo.get("bryson-denham").problem(), ControlGrid(p=10), strategy="pointwise", starts="single")
    assert sol.success, sol.message
    assert sol.max_violation <= 1e-6 and sol.terminal_error <= 1e-6 and sol.cost >= 4.0 - 1e-6


def test_time_scaled_bryson_denham_with_the_start_pipeline():
    """Time scaling and the default start pipeline (cold, equal intervals, warm from them with the
    strategy's ``warm()``) on 10 intervals: verified, never below the continuous optimum 4/(9l) = 4
    (closed form), and the time-scaled warm start no worse than the equal-interval start it began from."""
    sol = cpet.solve(zoo.get("bryson-denham").problem(), ControlGrid(p=10), strategy="pointwise")
    assert sol.success, sol.message
    assert sol.max_violation <= 1e-6 and sol.terminal_error <= 1e-6
    starts = {s.label: s for s in sol.starts}
    assert set(starts) == {"cold", "equal", "warm"} and all(s.status == "SUCCESS" for s in starts.values())
    assert 4.0 - 1e-6 <= sol.cost <= starts["equal"].cost * (1 + 1e-9)


def test_a_violation_between_stage_points_raises_the_margin():
    """Teo on 20 equal intervals: the first solve meets g ≤ 0 at every stage point but verify() finds
    g ≈ 3e-6 between them; the margin is raised and the next solve verifies, at the CasADi + IPOPT
    optimum 0.172700 of the same grid (2e-5 relative: the margin and tol 1e-6 cost a little)."""
    sol = cpet.solve(teo(), ControlGrid(p=20, time_scaling=False), strategy="pointwise", starts="single")
    first, last = sol.outer[0], sol.outer[-1]
    assert first.action is Action.VIOLATED and first.values["margin"] == 0.0 and first.violation > 1e-6
    assert last.action is Action.ACCEPT and last.values["margin"] > 0.0
    assert sol.success and sol.max_violation <= 1e-6, sol.message
    assert sol.cost == pytest.approx(0.172700, rel=2e-5)
    from cpet.solution_facts import _margins
    assert _margins(sol, teo()) == {"g": last.values["margin"]}      # what the figures and the report show


def test_an_unverified_point_is_never_success():
    """One outer step: the violation between stage points stays, and the status says so."""
    sol = cpet.solve(teo(), ControlGrid(p=20, time_scaling=False), strategy=Pointwise(max_outer=1),
                     starts="single")
    assert sol.status is Status.VERIFY_FAILED and not sol.success
    assert "g violated" in sol.message and sol.max_violation > 1e-6


def test_an_infeasible_problem_ends_with_what_is_known():
    """No control with |u| ≤ 1 keeps x ≥ 2 from x(0) = 0: no verified point, the constraint named."""
    pb = cpet.Problem(
        states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [u[0]], x0=[0.0], T=1.0,
        control_bounds=(-1, 1), running_cost=lambda t, x, u, p: u[0] ** 2,
        path=[cpet.PathConstraint("x_above_2", lambda t, x, u, p: 2.0 - x[0])],
    )
    sol = cpet.solve(pb, ControlGrid(p=4), strategy="pointwise", starts="single")
    assert not sol.success and sol.status is not Status.FEASIBLE
    assert "x_above_2" in sol.message


@pytest.mark.parametrize("family, scheme", [("constant", "rk4"), ("linear", "heun"), ("constant", "euler")])
def test_the_rows_are_g_plus_eta_at_the_stage_points_with_exact_gradients(family, scheme):
    """Stage 0 of every step is the step point, where ``trajectory`` evaluates the user's g
    independently (one mapped step function); the last row is g at T.  The Jacobian rows agree
    with central differences (h = 1e-6: error O(h²) ≈ 1e-8 on values of order 1)."""
    pb, eta = teo(), 0.01
    lay = ControlGrid(p=4, family=family, scheme=scheme, steps=3).layout(pb)
    fs = Pointwise().functionals(lay)
    ev = Evaluator(fs)
    z = initial_z(lay, None) + 0.3 * np.random.default_rng(0).standard_normal(lay.n)
    F, J = ev.values_and_jacobian(z, [eta])
    stages = {"rk4": 4, "heun": 2, "euler": 1}[scheme]
    rows = F[len(fs.outputs):]
    assert rows.size == fs.point_count == 4 * 3 * stages + 1 == len(fs.output_names) - len(fs.outputs)
    _, _, G = ev.trajectory(z, [eta])
    assert np.allclose(rows[:-1:stages], G[0, :-1] + eta, atol=1e-9)   # the stage time is inset by 1e-9 of a step
    assert rows[-1] == pytest.approx(G[0, -1] + eta, abs=1e-12)
    h = 1e-6
    fd = np.array([(ev.values(z + h * e, [eta]) - ev.values(z - h * e, [eta])) / (2 * h) for e in np.eye(lay.n)]).T
    assert np.allclose(J, fd, atol=1e-6)


def test_the_nlp_bounds_and_names_cover_every_row():
    lay = ControlGrid(p=3, steps=2).layout(teo())
    fs = Pointwise().functionals(lay)
    lower, upper = fs.bounds_g
    n = len(fs.outputs) - 1
    assert lower.size == upper.size == n + fs.point_count
    assert np.all(upper[n:] == 0.0) and np.all(lower[n:] == -np.inf)
    assert fs.output_names[len(fs.outputs)] == "pointwise[g]@0" and fs.output_names[-1] == f"pointwise[g]@{3 * 2 * 4}"


@pytest.mark.parametrize("field, value", [("margin0", -1e-3), ("margin0", float("nan")), ("margin0", "big"),
                                          ("max_outer", 0), ("max_outer", 2.5), ("max_retries", -1),
                                          ("max_retries", True)])
def test_bad_options_name_the_field(field, value):
    with pytest.raises(OptionsError, match=rf"Pointwise\.{field}: got"):
        Pointwise(**{field: value})


def test_a_problem_without_continuous_constraints_is_refused():
    pb = cpet.Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [u[0]], x0=[0.0], T=1.0,
                      running_cost=lambda t, x, u, p: (x[0] - 1) ** 2 + u[0] ** 2)
    with pytest.raises(OptionsError, match="'pointwise'.*strategy='direct'"):
        cpet.solve(pb, ControlGrid(p=3), strategy="pointwise")


def test_a_starting_margin_backs_the_constraint_off():
    """margin0 = 1e-3: every stage point keeps g ≤ −1e-3, so the first solve verifies at once and costs
    more than the same grid's optimum 0.172700 (CasADi + IPOPT); the margin is then lowered once, by 0.9×
    the slack the verified solution shows (``Margins.relax``), and the cost comes down towards it."""
    sol = cpet.solve(teo(), ControlGrid(p=20, time_scaling=False), strategy=Pointwise(margin0=1e-3),
                     starts="single")
    first, last = sol.outer[0], sol.outer[-1]
    assert first.action is Action.ACCEPT and first.values["margin"] == 1e-3 and first.cost > 0.172700 * (1 + 1e-4)
    assert len(sol.outer) == 2 and last.values["margin"] < 0.2e-3
    assert sol.success and sol.max_violation <= 1e-6, sol.message
    assert 0.172700 * (1 - 1e-5) < sol.cost < first.cost


def test_the_compact_form_for_c_code_has_the_same_rows():
    """``codegen=True`` compiles the interval-mapped form (``evaluate._mapped_functions``): the same values and
    Jacobian as the inlined sweep, round-off apart."""
    from cpet.evaluate import _mapped_functions

    lay = ControlGrid(p=4, family="linear", steps=3).layout(teo())
    fs = Pointwise().functionals(lay)
    ev = Evaluator(fs)
    z = initial_z(lay, None) + 0.3 * np.random.default_rng(1).standard_normal(lay.n)
    F, J = ev.values_and_jacobian(z, [0.02])
    Fm, Jm = _mapped_functions(fs)["FJ"](z, ev.data, [0.02])
    assert np.allclose(np.asarray(Fm).ravel(), F, rtol=1e-12, atol=1e-12)
    assert np.allclose(np.asarray(Jm), J, rtol=1e-12, atol=1e-12)
