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
