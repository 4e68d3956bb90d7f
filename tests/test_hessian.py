"""The interval-wise Hessian of the Lagrangian against CasADi's Hessian of the inlined sweep."""

import casadi as ca
import numpy as np
import pytest

from cpet import ControlGrid, zoo
from cpet.evaluate import Evaluator
from cpet.examples.gate import EXAMPLES as GATE
from cpet.hessian import lagrangian_hessian
from cpet.strategies import strategy_from


def inlined_hessian(ev):
    """∇²(σ F0 + λ·F_{1:}) by differentiating the fully inlined SX graph twice (the reference)."""
    fun = ev.function
    z, d, w = (ca.SX.sym(s, fun.size1_in(i)) for i, s in enumerate("zdw"))
    F = fun(z, d, w)
    sigma, lam = ca.SX.sym("s"), ca.SX.sym("l", F.numel() - 1)
    L = sigma * F[0] + (ca.dot(lam, F[1:]) if F.numel() > 1 else 0)
    return ca.Function("h", [z, d, w, sigma, lam], [ca.hessian(L, z)[0]])


@pytest.mark.parametrize("name, time_scaling, strategy, family", [
    ("hull-parameter", True, None, "constant"),          # a parameter in z
    ("hull-parameter", False, None, "constant"),         # no control at all (r = 0): the parameter alone in z
    ("brachistochrone", False, None, "constant"),        # free T as one z entry, θ_k = T
    ("bryson-denham", True, None, "constant"),           # exact penalty: ε in z, δ in w
    ("goddard", True, None, "constant"),                 # free T with time scaling, three states
    ("bryson-denham", True, "pointwise", "linear"),      # pointwise rows at every stage point and at T
    ("bryson-denham", False, "pointwise", "constant"),
    ("orbit-raising", True, None, "constant"),           # nodewise rows: u1² + u2² ≤ 1 at every control node
    ("orbit-raising", False, None, "linear"),            # ... at the p + 1 nodes of a piecewise-linear control
    ("orbit-raising", False, "pointwise", "constant"),   # nodewise rows with pointwise rows (none: no other constraint)
])
def test_matches_the_inlined_hessian(name, time_scaling, strategy, family, p=5):
    pb = zoo.get(name).problem()
    strategy = strategy_from(strategy, pb)
    grid = ControlGrid(p=p, time_scaling=time_scaling, family=family, steps=3)
    fs = strategy.functionals(grid.layout(pb, n_extra=strategy.n_extra))
    ev = Evaluator(fs)
    rng = np.random.default_rng(1)
    z = fs.layout.typical() * rng.uniform(0.3, 0.9, fs.layout.n)
    w, lam = rng.uniform(0.5, 2.0, fs.n_w), rng.uniform(-1.0, 1.0, fs.bounds_g[0].size)
    got = np.asarray(lagrangian_hessian(fs)(z, ev.data, w, 0.7, lam))
    ref = np.asarray(inlined_hessian(ev)(z, ev.data, w, 0.7, lam))
    assert np.allclose(got, ref, rtol=1e-9, atol=1e-11 * np.abs(ref).max())   # the same derivative, round-off apart


def test_one_interval_matches_the_inlined_hessian():
    """p = 1 on equal intervals with one control: z is 1 × 1, its empty slices 1 × 0."""
    test_matches_the_inlined_hessian("bryson-denham", False, "pointwise", "constant", p=1)


def test_waypoint_layouts_have_no_interval_hessian():
    example = GATE[0]
    pb = example.factory()
    strategy = strategy_from(example.strategy, pb)
    grid = example.grid if isinstance(example.grid, ControlGrid) else ControlGrid(p=6)
    fs = strategy.functionals(grid.layout(pb, n_extra=strategy.n_extra))
    assert fs.layout.waypoint_k and lagrangian_hessian(fs) is None
