"""The example registry: known answers (sources cited per test), factories and their keywords."""

import numpy as np
import pytest

import cpet
from cpet import ControlGrid
from cpet.examples import get
from cpet.examples.lq import lq, riccati_value, zoh_value
from cpet.examples.robot import arc_angle, robot_min_time

# Analytic minimum time of Problem E3: arc π − acos(1/3) = 1.91063 plus line 2√2 (problems.md, Ch. 3).
T_STAR = np.pi - np.arccos(1 / 3) + 2 * np.sqrt(2)


def test_analytic_reference_matches_the_thesis_digits():
    assert abs(arc_angle() - 1.91063) < 5e-6 and abs(T_STAR - 4.73906) < 5e-6


@pytest.mark.parametrize("p", [2, 4, 10])
def test_robot_min_time(p):
    sol = cpet.solve(robot_min_time(), ControlGrid(p=p), guess=1.0)
    assert sol.success, sol.message
    assert abs(sol.T - T_STAR) < 1e-4          # T within 1e-4 of 4.73906
    assert sol.terminal_error <= 1e-8           # terminal error ≤ 1e-8 (verify(), DOP853)
    assert sol.max_violation <= 1e-8


def test_lq_piecewise_constant_equals_exact_sampled_data_optimum():
    # zoh_value: exact discretization + discrete Riccati recursion, independent of the sweep.
    sol = cpet.solve(lq(), ControlGrid(p=20, time_scaling=False))
    assert sol.success
    assert abs(sol.cost / zoh_value(20) - 1) < 1e-8


def test_lq_fine_grid_reaches_the_continuous_riccati_value():
    # Continuous Riccati value x0ᵀP(0)x0 (scipy DOP853, rtol 1e-12); relative 1e-6 on a fine grid.
    sol = cpet.solve(lq(), ControlGrid(p=60, family="linear", time_scaling=False, steps=8))
    assert sol.success
    assert abs(sol.cost / riccati_value() - 1) < 1e-6
    assert sol.cost >= riccati_value() * (1 - 1e-9)  # a restricted control cannot beat the optimum


def test_teo_free_close_to_riccati_and_not_below():
    ex = get("teo-free")
    sol = cpet.solve(ex.problem(), ControlGrid(p=20, time_scaling=False))
    ref = ex.reference()
    assert sol.success and ref <= sol.cost <= ref * 1.03  # p = 20 equal intervals: within 3 % of the continuous optimum


def test_solution_record_fields():
    sol = cpet.solve(robot_min_time(), ControlGrid(p=2), guess=1.0)
    assert sol.sigma.shape == (2, 1) and sol.theta.shape == (2,) and sol.switching_times.shape == (3,)
    assert sol.x.shape == (3, sol.t.size) and sol.u.shape == (1, sol.t.size) and sol.costate.shape == sol.x.shape
    assert sol.status.value.startswith("solved") and sol.outer and sol.timing.build >= 0
    np.testing.assert_allclose(sol.switching_times[-1], sol.T)
    out = sol.evaluate([0.0, sol.T])
    np.testing.assert_allclose(out["x"][:, 0], [4.0, 0.0, np.pi / 2], atol=1e-12)
    np.testing.assert_allclose(out["x"][:2, 1], [0.0, 0.0], atol=1e-7)


@pytest.mark.parametrize("formulation, label", [("auto", "ipopt"), ("multiple-shooting", "ipopt, multiple shooting")])
def test_ipopt_backend_gives_the_same_answer(formulation, label):
    sol = cpet.solve(lq(), ControlGrid(p=20, time_scaling=False), nlp="ipopt", formulation=formulation)
    assert sol.success and sol.nlp == label
    assert abs(sol.cost / zoh_value(20) - 1) < 1e-8


def test_a_formulation_for_an_example_with_its_own_pipeline_is_refused():
    for name in ("logistics", "robot-one-obstacle"):   # discrete time; maxmin
        with pytest.raises(OptionsError, match=rf"formulation: example '{name}' is solved by its own pipeline"):
            reproduce(get(name), formulation="multiple-shooting")


def test_throw_raises_with_the_solution():
    with pytest.raises(cpet.SolveError) as info:
        cpet.solve(robot_min_time(), ControlGrid(p=2), nlp=cpet.nlp.SLSQP(maxiter=1), guess=1.0, throw=True)
    assert info.value.solution is not None and not info.value.solution.success


# -- the registry and the factories' keywords ------------------------------------------------------------------
from cpet import OptionsError, ProblemError  # noqa: E402
from cpet.examples import EXAMPLES  # noqa: E402
from cpet.reproduce import reproduce  # noqa: E402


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


@pytest.mark.parametrize("kw, match, error", [
    (dict(horizon=3), r"lq: unknown argument\(s\) \['horizon'\]", ProblemError),
    (dict(p=0), r"ControlGrid.p: got 0", OptionsError),
    (dict(strategy="magic"), r"strategy: unknown strategy 'magic'", OptionsError),
    (dict(nlp="snopt"), r"nlp: unknown backend 'snopt'", OptionsError),
], ids=["unknown-keyword", "p-zero", "strategy", "nlp"])
def test_example_reproduce(kw, match, error):
    with pytest.raises(error, match=match):
        reproduce(get("lq"), **kw)


def test_runner_example_reproduce_rejects_unknown_keywords():
    with pytest.raises(ProblemError, match=r"logistics: unknown argument\(s\) \['bogus'\]; it takes \["):
        reproduce(get("logistics"), bogus=1)
