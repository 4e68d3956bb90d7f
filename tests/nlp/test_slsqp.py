"""The NLP backends: SLSQP's step-bounded restart after a NaN trial point, and the registry."""

import numpy as np
import pytest

from cpet.nlp.base import NLP, NLPStatus
from cpet.nlp.slsqp import SLSQP


class Quadratic:
    """min (z − 1)², undefined (NaN) for z > 1.5; no constraints.  From z0 = −5 SLSQP's first
    step (unit Hessian, objective not scaled) goes to z = −5 + 12 = 7, where F is NaN."""

    nfev = njev = 0
    problem = None

    def values_and_jacobian(self, z, w, data=None):
        self.nfev += 1
        self.njev += 1
        if z[0] > 1.5:
            return np.array([np.nan]), np.array([[np.nan]])
        return np.array([(z[0] - 1.0) ** 2]), np.array([[2.0 * (z[0] - 1.0)]])

    def values(self, z, w, data=None):
        return self.values_and_jacobian(z, w)[0]

    def trajectory(self, z, w, data=None):
        raise RuntimeError("no trajectory in this test")


def nlp():
    return NLP(Quadratic(), np.zeros(0), np.array([-5.0]), np.array([-10.0]), np.array([10.0]),
               np.zeros(0), np.zeros(0))


def test_without_restarts_the_nan_step_ends_the_solve():
    res = SLSQP(objective_scale=1.0, restarts=0).solve(nlp())
    assert res.status is NLPStatus.NUMERICAL and res.z[0] == -5.0      # the best iterate: the start


def test_restart_with_a_step_bound_reaches_the_minimum():
    res = SLSQP(objective_scale=1.0).solve(nlp())
    assert res.success, res.message
    assert res.z[0] == pytest.approx(1.0, abs=1e-6)             # the analytic minimizer z = 1
    assert "restarted with a step bound" in res.message


def test_backend_registry_resolves_names_classes_and_instances():
    from cpet import OptionsError
    from cpet.nlp import BACKENDS, NLPBackend, backend

    for name, cls in BACKENDS.items():
        assert isinstance(backend(name), cls) and isinstance(backend(cls), NLPBackend)
        assert backend(cls()).name == name
    with pytest.raises(OptionsError, match=r"nlp: unknown backend 'snopt'; use one of \['ipopt', 'slsqp'\]"):
        backend("snopt")


@pytest.mark.parametrize("kw, match", [
    (dict(ftol=-1.0), r"SLSQP.ftol: got -1.0"), (dict(maxiter=0), r"SLSQP.maxiter: got 0"),
    (dict(restarts=-1), r"SLSQP.restarts: got -1"), (dict(objective_scale="big"), r"SLSQP.objective_scale: got 'big'"),
])
def test_slsqp_settings_are_checked(kw, match):
    from cpet import OptionsError

    with pytest.raises(OptionsError, match=match):
        SLSQP(**kw)


def test_restarts_share_the_iteration_limit():
    """The way from z0 = −5 to z = 1 in boxes of radius 0.1·2^k takes several re-centred restarts
    (13 iterations in all); with maxiter = 4 they end together at 4 iterations, MAX_ITER, instead
    of 4 iterations each."""
    res = SLSQP(objective_scale=1.0, maxiter=4).solve(nlp())
    assert res.status is NLPStatus.MAX_ITER, res.message
    assert res.nit <= 4
    unlimited = SLSQP(objective_scale=1.0).solve(nlp())
    assert unlimited.success and unlimited.nit > 4                  # the limit, not the problem, stopped it


def test_an_objective_that_vanishes_at_the_start_is_scaled_by_its_gradient():
    """The zoo's moon lander from thrust 0: fuel ∫thrust is 0 there, and the factor 1/|F0(z0)| (clipped at
    1e6) makes SLSQP's line search fail at once; scaled by its gradient, the time-scaled start itself
    reaches the analytic optimum J* = 1.4203126 (zoo.analytic.moon_lander_optimum, 1e-6)."""
    from cpet import ControlGrid, solve
    from cpet.zoo import analytic, get

    sol = solve(get("moon-lander").problem(), ControlGrid(p=20), starts="single")
    assert sol.success
    assert sol.cost == pytest.approx(analytic.moon_lander_optimum()[0], rel=1e-6)


def test_a_vanishing_objective_is_not_stopped_far_from_its_optimum():
    """ẋ = u1 + u2 from 0, maximize x(1) with u1² + u2² ≤ 1: J = −x(1) is 0 at the start and −√2 at the
    optimum (analytic).  At the factor 1e6 SLSQP stops "successfully" near the start."""
    from cpet import ControlGrid, PathConstraint, Problem, solve

    pb = Problem(states=["x"], controls=["u1", "u2"], dynamics=lambda t, x, u, p: [u[0] + u[1]], x0=[0.0], T=1.0,
                 control_bounds=(-1.0, 1.0), terminal_cost=lambda T_, x, p: -x[0],
                 path=[PathConstraint("disc", lambda t, x, u, p: u[0] ** 2 + u[1] ** 2 - 1.0)])
    sol = solve(pb, ControlGrid(p=4, time_scaling=False), "direct")
    assert sol.success and sol.cost == pytest.approx(-np.sqrt(2.0), rel=1e-8)
