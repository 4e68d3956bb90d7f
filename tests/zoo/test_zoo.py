"""The problem zoo: registry, metadata, closed-form optima, and cpet against the independent reference.

Reference values come from ``benchmarks/zoo_reference.py`` (CasADi + IPOPT
Radau collocation of the same P equal-interval piecewise-constant control,
written without cpet, re-simulated with DOP853) stored in
``benchmarks/results/zoo_reference.json``.
"""

from __future__ import annotations

import json
import math
import pathlib

import numpy as np
import pytest

from cpet import ControlGrid, Problem, solve, zoo
from cpet.errors import ProblemError
from cpet.zoo import FEATURES, ZOO, ZooProblem, analytic, mechanics

REFERENCE = pathlib.Path(__file__).resolve().parents[2] / "benchmarks" / "results" / "zoo_reference.json"

# problems whose published value is a closed form derived in the zoo (analytic.py, mechanics.py)
ANALYTIC = ("bryson-denham", "hull-parameter", "hypersensitive-linear", "min-time-double-integrator-2d",
            "brachistochrone", "moon-lander", "hanging-chain")


@pytest.fixture(scope="module")
def reference() -> dict:
    with open(REFERENCE) as fh:
        return json.load(fh)["problems"]


# ----------------------------------------------------------------------------- registry and metadata
def test_registry_has_at_least_sixteen_problems_keyed_by_name():
    assert len(ZOO) >= 16
    assert all(entry.name == name for name, entry in ZOO.items())


def test_every_feature_is_covered_by_some_problem():
    covered = {f for entry in ZOO.values() for f in entry.features}
    assert covered == set(FEATURES)


@pytest.mark.parametrize("name", sorted(ZOO))
def test_entry_builds_a_problem_with_complete_metadata(name):
    entry = ZOO[name]
    pb = entry.problem()
    assert isinstance(pb, Problem) and pb.name == name
    assert entry.summary.strip() and len(entry.source) > 40 and entry.features
    assert set(entry.features) <= set(FEATURES)
    assert math.isfinite(entry.published) and entry.P >= 1
    assert ("free-T" in entry.features) == pb.free_T == ("fixed-T" not in entry.features)
    assert ("parameters" in entry.features) == bool(pb.params)
    assert ("multi-control" in entry.features) == (pb.r > 1)
    has_terminal = bool(pb.terminal) or any(c.kind == "eq" for c in pb.canonical)
    assert ("terminal-equality" in entry.features) == has_terminal
    if {"state-path", "mixed-path"} & set(entry.features):
        assert pb.path
    assert pb.terminal_cost is not None or pb.running_cost is not None


def test_get_returns_the_entry_and_names_the_known_ones():
    assert zoo.get("goddard") is ZOO["goddard"]
    with pytest.raises(ProblemError, match="bryson-denham"):
        zoo.get("no-such-problem")


@pytest.mark.parametrize("change", [{"name": "Not_Kebab"}, {"features": ("fixed-T", "wobbly")}, {"P": 0},
                                    {"source": " "}])
def test_zoo_problem_rejects_bad_metadata(change):
    fields = dict(name="ok-name", summary="s", factory=analytic.bryson_denham, P=10, published=1.0,
                  source="a source", features=("fixed-T",))
    with pytest.raises(ProblemError):
        ZooProblem(**{**fields, **change})


# ----------------------------------------------------------------------------- closed forms against the sources
def test_closed_forms_agree_with_the_numbers_the_sources_print():
    # PSOPT doc/SQP_ALL_EXAMPLES.csv bryson_denham 3.999539 (IPOPT, 50 nodes): agreement to its 1.2e-4 error
    assert analytic.bryson_denham_optimum() == pytest.approx(3.999539, rel=2e-4)
    # dymos test_brachistochrone_birkhoff_constraints.py asserts t_f = 1.8016 with tolerance 1e-4
    assert analytic.brachistochrone_optimum() == pytest.approx(1.8016, rel=1e-4)
    # dymos test_flying_robot.py asserts t_f = 20
    assert analytic.min_time_double_integrator_optimum() == pytest.approx(20.0, rel=1e-12)
    J, t_switch, T = analytic.moon_lander_optimum()
    # PSOPT doc/SQP_ALL_EXAMPLES.csv moon 1.420400 (printed to 7 digits, 50 nodes)
    assert J == pytest.approx(1.4204, rel=1e-4)
    # dymos test_moon_landing_problem.py: final mass 0.3953 (tolerance 1e-3); m_f = 1 − J/E
    assert 1 - J / analytic.MOON["E"] == pytest.approx(0.3953, rel=1e-3)
    assert 0 < t_switch < T
    # PSOPT doc/SQP_ALL_EXAMPLES.csv chain 5.068480 (printed to 7 digits)
    assert mechanics.hanging_chain_optimum() == pytest.approx(5.068480, abs=1e-6)


def test_linear_hypersensitive_closed_form_matches_dymos_formula():
    """dymos test_hyper_sensitive.py TestHyperSensitive.solution(tf), written independently of ours."""
    tf, s2 = 10.0, np.sqrt(2)
    val = s2 * tf
    c1 = (1.5 * np.exp(-val) - 1) / (np.exp(-val) - np.exp(val))
    c2 = (1 - 1.5 * np.exp(val)) / (np.exp(-val) - np.exp(val))
    J = 0.5 * (c1 ** 2 * (1 + s2) * np.exp(2 * val) + c2 ** 2 * (1 - s2) * np.exp(-2 * val)
               - (1 + s2) * c1 ** 2 - (1 - s2) * c2 ** 2)
    assert analytic.hypersensitive_linear_optimum(tf) == pytest.approx(J, rel=1e-12)  # two closed forms, rounding only


def test_hull_closed_form_matches_dymos_solution():
    """dymos test_hull_problem.py: xf = x0 − c x0 td/(1 + c td), uf = −c x0/(1 + c td)."""
    c, x0, td = 5.0, 1.5, 5.0
    xf, uf = x0 - c * x0 * td / (1 + c * td), -c * x0 / (1 + c * td)
    assert analytic.hull_optimum() == pytest.approx(c * xf ** 2 / 2 + td * uf ** 2 / 2, rel=1e-14)


# ----------------------------------------------------------------------------- the reference file
def test_reference_covers_every_problem_and_is_consistent(reference):
    for name, entry in ZOO.items():
        rec = reference[name]
        assert rec["P"] == entry.P
        runs = [rec] + ([rec["at_P50"]] if entry.P != 50 else [])
        for run in runs:
            assert run["ipopt_status"] == "Solve_Succeeded", name
            # collocation vs DOP853 re-simulation of the same control: the mesh is converged to 1e-7
            assert run["resimulated_cost"] == pytest.approx(run["objective"], rel=1e-6, abs=1e-9), name
            assert run["terminal_error"] < 1e-6 and run["max_violation"] < 1e-6, name


@pytest.mark.parametrize("name", ANALYTIC)
def test_reference_at_p50_is_within_one_percent_above_the_closed_form(name, reference):
    entry = ZOO[name]
    run = reference[name] if entry.P == 50 else reference[name]["at_P50"]
    # equal-interval piecewise-constant controls are a restriction: never below J* (up to the
    # reference's 1e-7 mesh tolerance), and the issue asks for 1 % at P = 50
    gap = (run["resimulated_cost"] - entry.published) / abs(entry.published)
    assert -1e-7 <= gap < 0.01


# ----------------------------------------------------------------------------- cpet against the reference
# Both solve the same NLP.  1e-5 relative: solve()'s SLSQP stops at tol 1e-6 on costs of order 1-20, and the
# reference is converged to 1e-7.  Bryson–Denham 2e-5: verify() accepts x ≤ l + 1e-6 (solve's tol), and
# dJ*/dl = −4/(9 l²) = −36, i.e. up to 3.6e-5 absolute (9e-6 relative) below the reference.
RTOL = {"bryson-denham": 2e-5}


def _compare(name, reference, guess=None):
    entry = ZOO[name]
    sol = solve(entry.problem(), ControlGrid(p=entry.P, time_scaling=False), guess=guess)
    assert sol.success, sol.message
    assert sol.cost == pytest.approx(reference[name]["resimulated_cost"], rel=RTOL.get(name, 1e-5))


@pytest.mark.parametrize("name", ANALYTIC)
def test_cpet_equal_intervals_default_matches_reference(name, reference):
    """Plain ``solve(problem, ControlGrid(p=P, time_scaling=False))``.  Hanging chain (slope 0:
    d√(1+u²)/du = 0) does not open from the default guess; the start pipeline repeats it from the constant
    control that violates the constraints least."""
    _compare(name, reference)


@pytest.mark.parametrize("name, guess", [("moon-lander", 0.6), ("hanging-chain", lambda t: 8.0 * (t - 0.25))])
def test_cpet_equal_intervals_with_a_guess_matches_reference(name, guess, reference):
    """With the sources' own starts; hanging-chain's guess is COPS' start 4|b − a|(t − 1/4)."""
    _compare(name, reference, guess)


# ----------------------------------------------------------------------------- the default solve
# Time scaling (the default) may only improve on the equal-interval reference of the same P (1e-6 relative
# slack), and cannot go below the continuous optimum: by 1e-6 relative for the closed forms (ANALYTIC), by
# 1e-5 for values printed by other solvers (COPS prints 6 digits of its own discretization: Goddard's
# -1.01283 is above the continuous optimum, which a verified 20-interval control reaches to -1.0128369).
#: Published values known only as a discretized solver's result, to the tolerance its source checks them
#: at: robot-arm's 9.14138 is COPS' trapezoidal value at nh = 200, checked at rtol 1e-4 by
#: MadNLP/COPSBenchmark.jl; cpet's verified time-scaled solution reaches 9.14091 (the entry's notes).
SOLVER_RTOL = {"robot-arm": 1e-4}

FAST = ("bryson-denham", "hull-parameter", "min-time-double-integrator-2d", "brachistochrone", "moon-lander",
        "hanging-chain", "goddard", "linear-tangent-steering")


def _default(name, reference):
    entry = ZOO[name]
    sol = solve(entry.problem(), ControlGrid(p=entry.P))
    assert sol.success, sol.message
    assert sol.max_violation <= 1e-6 and sol.terminal_error <= 1e-6
    ref = reference[name]["resimulated_cost"]
    assert sol.cost <= ref + 1e-6 * max(1.0, abs(ref))
    floor = 1e-6 if name in ANALYTIC else SOLVER_RTOL.get(name, 1e-5)
    assert sol.cost >= entry.published - floor * max(1.0, abs(entry.published))


@pytest.mark.parametrize("name", FAST)
def test_default_solve_succeeds_and_beats_the_equal_interval_reference(name, reference):
    _default(name, reference)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(ZOO))
def test_default_solve_of_every_zoo_problem(name, reference):
    """Every zoo problem, hypersensitive included: its SLSQP starts stop at the iteration limit (FEASIBLE,
    1.33210) and the polish start (IPOPT, exact Hessian) converges from there."""
    _default(name, reference)
