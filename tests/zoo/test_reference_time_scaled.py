"""The time-scaled CasADi collocation of ``benchmarks/zoo_reference.py`` (the baseline of cpet's default
solve in ``benchmarks/compare_zoo.py``): with its interval durations pinned to T/P it is the
equal-interval NLP, and free it can only do better."""

import pathlib
import sys

import casadi as ca
import numpy as np
import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "benchmarks"))
import zoo_reference as zr  # noqa: E402

OPTS = {"ipopt.tol": 1e-10, "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False}


def _solve(problem, args):
    solver = ca.nlpsol("t", "ipopt", problem, OPTS)
    sol = solver(**args)
    assert solver.stats()["success"]
    return float(sol["f"])


def test_pinned_durations_reproduce_the_equal_interval_optimum():
    """Orbit raising (the thrust acceleration depends on t, so the element times t_k + (e + τ_j)·h_k
    must be right): the durations fixed at T/P give the equal-interval NLP's optimum, to IPOPT's
    tolerance (1e-8 relative)."""
    spec = zr.SPECS["orbit-raising"]
    guess = zr.first_guess(spec, spec.P)
    equal = _solve(*zr.transcribe(spec, spec.P, 1, guess)[:2])
    problem, args, _, _ = zr.transcribe(spec, spec.P, 1, guess, time_scaled=True)
    args["lbx"][:spec.P] = args["ubx"][:spec.P] = spec.T / spec.P       # d: the first P decisions
    assert _solve(problem, args) == pytest.approx(equal, rel=1e-8)


def test_unequal_durations_put_a_time_varying_path_constraint_at_its_times():
    """A path constraint that depends on t (x1 ≤ 0.2 + 0.3 t, active on an arc), durations pinned
    unequal (0.05 and 0.15 alternating): the re-simulated control (DOP853 on the real interval
    times) keeps it to 1e-4 and touches it.  Read at equal-interval times instead, the collocation
    points' times would be off by up to 0.05, and the constraint would not be active anywhere."""
    spec = zr.Spec(P=10, n=2, r=1, f=lambda t, x, u, p: [x[1], u[0]], x0=[0, 0], T=1.0,
                   L=lambda t, x, u, p: -x[0] + 0.01 * u[0] ** 2, u_bounds=(-5, 5),
                   path=(lambda t, x, u, p: x[0] - 0.2 - 0.3 * t,))
    d = np.tile([0.05, 0.15], spec.P // 2)
    problem, args, unpack, _ = zr.transcribe(spec, spec.P, 4, zr.first_guess(spec, spec.P), time_scaled=True)
    args["lbx"][:spec.P] = args["ubx"][:spec.P] = d
    solver = ca.nlpsol("t", "ipopt", problem, OPTS)
    sol = solver(**args)
    assert solver.stats()["success"]
    U, T, p, _, dd = (np.asarray(v, dtype=float) for v in unpack(sol["x"]))
    check = zr.resimulate(spec, U.reshape(spec.P, 1), float(T.ravel()[0]), p.reshape(-1), dd.reshape(-1))
    assert check["max_path_value"] > -1e-3            # the constraint is active somewhere
    assert check["max_violation"] <= 1e-4


def test_free_durations_do_not_end_above_the_equal_interval_solution():
    """Warm from the equal-interval solution, the time-scaled NLP (which contains that point) ends
    at or below it; re-simulated with the solved durations, its cost matches the collocation
    cost to 1e-4 (one Radau element of degree 3 per interval; measured 1.5e-5)."""
    spec = zr.SPECS["van-der-pol"]
    equal = zr.solve_once(spec, spec.P, 1, zr.first_guess(spec, spec.P))
    warm = zr.solve_once(spec, spec.P, 1, equal["guess"], time_scaled=True)
    assert warm["success"] and warm["objective"] <= equal["objective"] + 1e-9
    assert np.sum(warm["d"]) == pytest.approx(spec.T, rel=1e-12)
    check = zr.resimulate(spec, warm["U"], warm["T"], warm["p"], warm["d"])
    assert check["resimulated_cost"] == pytest.approx(warm["objective"], rel=1e-4)
