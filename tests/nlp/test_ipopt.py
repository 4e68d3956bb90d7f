"""IPOPT: its exact Hessian, its values against SLSQP and analytic optima, warm starts across a
continuation, NaN trial points, and the honest mapping of its return status."""

import casadi as ca
import numpy as np
import pytest

from cpet import ControlGrid, OptionsError, PathConstraint, Problem, solve, zoo
from cpet.evaluate import Evaluator
from cpet.nlp import IPOPT, SLSQP
from cpet.nlp.base import NLP, NLPResult, NLPStatus
from cpet.nlp.ipopt import _derivatives, _status
from cpet.solution import Status
from cpet.strategies import Direct, ExactPenalty
from cpet.strategies.base import judge
from cpet.verification import Verification


def cart():
    """The README's cart: rest to rest over 1 m in 2 s, least ∫u², speed ≤ 0.7 at every instant."""
    return Problem(states=["position", "speed"], controls=["force"], dynamics=lambda t, x, u, p: [x[1], u[0]],
                   x0=[0.0, 0.0], T=2.0, control_bounds=(-5.0, 5.0), running_cost=lambda t, x, u, p: u[0] ** 2,
                   terminal={"position": 1.0, "speed": 0.0},
                   path=[PathConstraint("speed_limit", lambda t, x, u, p: x[1] - 0.7)], name="cart")


def log_barrier():
    """x' = u, x(0) = 1, min ∫_0^1 (u + 3)² dt − 0.1 log x(1), |u| ≤ 5.

    By Jensen the optimum is a constant u* with 2(u* + 3) = 0.1 / (1 + u*), i.e.
    u*² + 4u* + 2.95 = 0, u* = −2 + √1.05; the cost is NaN wherever x(1) = 1 + ∫u ≤ 0,
    which the running cost's own minimizer u ≡ −3 (x(1) = −2) lies in.
    """
    return Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [u[0]], x0=[1.0], T=1.0,
                   control_bounds=(-5.0, 5.0), running_cost=lambda t, x, u, p: (u[0] + 3) ** 2,
                   terminal_cost=lambda T, x, p: -0.1 * np.log(x[0]), name="log-barrier")


U_STAR = -2.0 + np.sqrt(1.05)
LOG_BARRIER_OPTIMUM = (U_STAR + 3.0) ** 2 - 0.1 * np.log(1.0 + U_STAR)


def test_exact_hessian_matches_finite_differences_of_the_gradient():
    """hess_lag at a point against central differences of the AD gradient of the Lagrangian."""
    pb = cart()
    grid = ControlGrid(p=4)
    ev = Evaluator(ExactPenalty().functionals(grid.layout(pb, n_extra=1)))
    nlp, der = _derivatives(ev, exact=True)
    rng = np.random.default_rng(3)
    n = nlp["x"].numel()
    zeta = np.concatenate([rng.uniform(-0.5, 0.5, 4), np.full(n - 4, 0.5)])
    par = np.concatenate([ev.data, [100.0, 0.0], rng.uniform(0.5, 2.0, n)])
    lam = rng.uniform(-1, 1, nlp["g"].numel())
    U = np.asarray(der["hess_lag"](zeta, par, 1.0, lam))
    H = np.triu(U) + np.triu(U, 1).T
    grad_l = ca.Function("gl", [nlp["x"], nlp["p"]],
                         [ca.gradient(nlp["f"] + ca.dot(ca.DM(lam), nlp["g"]), nlp["x"])])
    h = 1e-6
    fd = np.column_stack([(np.asarray(grad_l(zeta + h * e, par)) - np.asarray(grad_l(zeta - h * e, par))).ravel() / (2 * h)
                          for e in np.eye(n)])
    assert np.allclose(H, fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())   # central differences: error O(h²)


@pytest.mark.parametrize("name", ["hull-parameter", "brachistochrone"])
def test_exact_ipopt_reaches_slsqp_value(name):
    """The same verified cost as SLSQP's in the same test, to 1e-6 relative."""
    entry = zoo.get(name)
    grid = ControlGrid(p=entry.P)
    ref = solve(entry.problem(), grid, nlp="slsqp", starts="single")
    sol = solve(entry.problem(), grid, nlp=IPOPT(), starts="single")
    assert ref.status is Status.SUCCESS and sol.status is Status.SUCCESS, (ref.message, sol.message)
    assert sol.cost == pytest.approx(ref.cost, rel=1e-6)


def test_warm_start_cuts_the_iterations_of_a_continuation():
    """The exact penalty on the cart: each outer step resumes from the last with its multipliers."""
    grid = ControlGrid(p=6)
    warm = solve(cart(), grid, nlp=IPOPT(), starts="single")
    cold = solve(cart(), grid, nlp=IPOPT(warm_start=False), starts="single")
    assert len(warm.outer) >= 3 and len(cold.outer) >= 3
    assert warm.cost == pytest.approx(cold.cost, rel=1e-6)
    assert warm.nit < 0.75 * cold.nit, (warm.nit, cold.nit)


def test_a_nan_trial_point_does_not_end_the_solve():
    """IPOPT's line search backs off from the NaN region and converges to the analytic optimum;
    SLSQP without restarts steps into that region from the same start and stops."""
    pb, grid = log_barrier(), ControlGrid(p=4, time_scaling=False)
    lay = grid.layout(pb)
    ev = Evaluator(Direct().functionals(lay))
    assert np.isnan(ev.values(np.full(lay.n, -3.0))[0])
    sol = solve(pb, grid, nlp=IPOPT(), starts="single", guess=0.0)
    assert sol.status is Status.SUCCESS, sol.message
    assert sol.cost == pytest.approx(LOG_BARRIER_OPTIMUM, rel=1e-8)
    stopped = solve(pb, grid, nlp=SLSQP(restarts=0), starts="single", guess=0.0)
    assert stopped.status is Status.NUMERICAL


def test_acceptable_level_is_not_converged():
    F = np.array([1.0, 0.0])
    assert _status("Solve_Succeeded", F) is NLPStatus.CONVERGED
    assert _status("Solved_To_Acceptable_Level", F) is NLPStatus.ACCEPTABLE
    assert _status("Solve_Succeeded", np.array([np.nan])) is NLPStatus.NUMERICAL
    assert _status("Maximum_Iterations_Exceeded", F) is NLPStatus.MAX_ITER
    res = NLPResult(np.zeros(1), 1.0, NLPStatus.ACCEPTABLE, "IPOPT: Solved_To_Acceptable_Level", 5, 5, 5)
    ver = Verification(ok=True, cost=1.0, max_violation=0.0)
    assert judge(res, ver, 1e-6)[0] is Status.FEASIBLE              # feasible, not proven optimal


@pytest.mark.parametrize("kw, match", [
    (dict(hessian="bfgs"), r"IPOPT.hessian: got 'bfgs'"), (dict(tol=0.0), r"IPOPT.tol: got 0.0"),
    (dict(maxiter=0), r"IPOPT.maxiter: got 0"), (dict(warm_start="yes"), r"IPOPT.warm_start: got 'yes'"),
])
def test_bad_options_name_the_field(kw, match):
    with pytest.raises(OptionsError, match=match):
        IPOPT(**kw)


def test_the_default_hessian_is_exact_on_small_nlps_and_limited_memory_on_large_ones():
    # the threshold is measured (EXACT_MAX_NZ's comment: benchmarks/scaling.py on teo-free)
    from cpet.nlp.ipopt import EXACT_MAX_NZ

    assert IPOPT().hessian == "auto"
    assert IPOPT().hessian_for(EXACT_MAX_NZ) == "exact" and IPOPT().hessian_for(EXACT_MAX_NZ + 1) == "limited-memory"
    assert IPOPT(hessian="exact").hessian_for(10_000) == "exact"
    assert IPOPT(hessian="limited-memory").hessian_for(5) == "limited-memory"


@pytest.mark.parametrize("hessian, exact", [("exact", True), ("limited-memory", False)])
def test_a_result_says_whether_newton_steps_on_the_exact_hessian_produced_it(hessian, exact):
    """The flag the strategies read before resuming an acceptable stop (``strategies.base.resume_maxiter``);
    the log-barrier optimum is analytic (log_barrier docstring), 1e-6 relative."""
    sol = solve(log_barrier(), ControlGrid(p=1, time_scaling=False), nlp=IPOPT(hessian=hessian), starts="single")
    assert sol.cost == pytest.approx(LOG_BARRIER_OPTIMUM, rel=1e-6)
    ev = Evaluator(Direct().functionals(ControlGrid(p=1, time_scaling=False).layout(log_barrier())))
    lb, ub = ev.fs.bounds_g
    res = IPOPT(hessian=hessian).solve(NLP(ev, np.zeros(0), np.array([0.0]), np.array([-5.0]), np.array([5.0]), lb, ub))
    assert res.exact_hessian is exact and res.status is NLPStatus.CONVERGED
    assert SLSQP().solve(NLP(ev, np.zeros(0), np.array([0.0]), np.array([-5.0]), np.array([5.0]), lb, ub)).exact_hessian is False


@pytest.mark.parametrize("backend_", [IPOPT(), SLSQP()], ids=["ipopt", "slsqp"])
def test_an_nlp_caps_the_backends_iteration_limit(backend_):
    """NLP.maxiter (a resume's budget): one iteration allowed, one taken, not converged from u = 0; the
    backend's own limit applies without it (the log-barrier optimum, analytic, 1e-6 relative)."""
    from dataclasses import replace

    ev = Evaluator(Direct().functionals(ControlGrid(p=1, time_scaling=False).layout(log_barrier())))
    lb, ub = ev.fs.bounds_g
    nlp = NLP(ev, np.zeros(0), np.array([0.0]), np.array([-5.0]), np.array([5.0]), lb, ub)
    capped = backend_.solve(replace(nlp, maxiter=1))
    assert capped.nit <= 1 and capped.status is NLPStatus.MAX_ITER
    full = backend_.solve(nlp)
    assert full.status is NLPStatus.CONVERGED and full.f == pytest.approx(LOG_BARRIER_OPTIMUM, rel=1e-6)
