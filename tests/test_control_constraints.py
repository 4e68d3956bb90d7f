"""Continuous constraints on the control alone, imposed as rows at the control nodes."""

import json
from pathlib import Path

import numpy as np
import pytest

from cpet import ControlGrid, PathConstraint, Problem, solve, zoo
from cpet.control_constraints import at_nodes, node_imposed
from cpet.errors import OptionsError
from cpet.evaluate import Evaluator, _mapped_functions
from cpet.families import family
from cpet.shooting import ShootingEvaluator
from cpet.strategies import Direct, ExactPenalty, Pointwise

REFERENCE = Path(__file__).parents[1] / "benchmarks" / "results" / "zoo_reference.json"


def thrust(T=1.0, path=None):
    """ẋ = u1 + u2 from 1, maximize x(T) with u1² + u2² ≤ 1: u1 = u2 = 1/√2 throughout, x(T) = 1 + √2 T,
    which a piecewise-constant control attains exactly (the analytic optimum)."""
    return Problem(states=["x"], controls=["u1", "u2"], dynamics=lambda t, x, u, p: [u[0] + u[1]],
                   x0=[1.0], T=T, control_bounds=(-1.0, 1.0), terminal_cost=lambda T_, x, p: -x[0],
                   path=path or [PathConstraint("disc", lambda t, x, u, p: u[0] ** 2 + u[1] ** 2 - 1.0)],
                   name="thrust")


def test_a_constraint_on_the_control_alone_is_imposed_at_the_nodes():
    pb = thrust(path=[PathConstraint("disc", lambda t, x, u, p: u[0] ** 2 + u[1] ** 2 - 1.0),
                      PathConstraint("budget", lambda t, x, u, p: u[0] + u[1] - 1.2),
                      PathConstraint("state", lambda t, x, u, p: x[0] - 2.0),
                      PathConstraint("mixed", lambda t, x, u, p: u[0] + x[0] / 6),
                      PathConstraint("timed", lambda t, x, u, p: u[0] - t)])
    assert at_nodes(pb, family("constant")) == [0, 1]           # state, mixed and timed stay continuous
    # a piecewise-linear control runs between nodes: exact there for g convex along the segment (affine, or a
    # quadratic with a constant positive semidefinite Hessian); a concave or non-quadratic one stays continuous
    assert at_nodes(pb, family("linear")) == [0, 1]
    other = thrust(path=[PathConstraint("concave", lambda t, x, u, p: 1.0 - u[0] ** 2 - u[1] ** 2),
                         PathConstraint("quartic", lambda t, x, u, p: u[0] ** 4 - 0.5)])
    assert at_nodes(other, family("linear")) == [] and at_nodes(other, family("constant")) == [0, 1]
    assert node_imposed(zoo.get("orbit-raising").problem(), family("constant"),
                        zoo.get("orbit-raising").problem().path[0])


def test_the_node_rows_are_the_constraint_at_every_node_with_its_margin_and_exact_jacobian():
    """Rows g(σ_k) + η (w) ≤ 0, named ``nodes[g]@node k``; Jacobian 2σ_k on σ_k's entries only."""
    pb = zoo.get("orbit-raising").problem()
    layout = ControlGrid(p=5, time_scaling=False, steps=2).layout(pb, ExactPenalty.n_extra)
    fs = ExactPenalty().functionals(layout)
    ev = Evaluator(fs)
    rows = [i for i, name in enumerate(fs.output_names) if name.startswith("nodes[unit_thrust]@node ")]
    assert len(rows) == 5 and not any(name.startswith("Delta[") for name in fs.output_names)
    z = np.random.default_rng(2).uniform(-0.9, 0.9, layout.n)
    w = np.array([10.0, 0.125])                   # δ, η[unit_thrust]
    F, J = ev.values_and_jacobian(z, w)
    sigma = layout.sigma_matrix(z)
    assert np.allclose(F[rows], np.sum(sigma ** 2, axis=1) - 1.0 + 0.125, rtol=0, atol=1e-14)
    expected = np.zeros((5, layout.n))
    for k in range(5):
        expected[k, 2 * k:2 * k + 2] = 2 * sigma[k]
    assert np.allclose(J[rows], expected, rtol=0, atol=1e-14)
    lo, hi = fs.bounds_g
    assert np.all(lo[np.array(rows) - 1] == -np.inf) and np.all(hi[np.array(rows) - 1] == 0.0)


@pytest.mark.parametrize("time_scaling", [False, True])
def test_the_mapped_and_lifted_forms_carry_the_same_node_rows(time_scaling):
    """The compact form (C code) and the multiple-shooting lift evaluate the same rows as the inlined
    graph (the same arithmetic, summed in another order: 1e-12 relative)."""
    pb = zoo.get("orbit-raising").problem()
    grid = ControlGrid(p=4, time_scaling=time_scaling, steps=3)
    layout = grid.layout(pb, ExactPenalty.n_extra)
    fs = ExactPenalty().functionals(layout)
    ev = Evaluator(fs)
    z = np.clip(layout.typical() * np.random.default_rng(5).uniform(0.2, 0.9, layout.n), *layout.bounds())
    w = np.array([10.0, 0.0])
    F, J = ev.values_and_jacobian(z, w)
    mapped = _mapped_functions(fs)
    Fm, Jm = (np.asarray(a) for a in mapped["FJ"](z, ev.data, w))
    assert np.allclose(Fm.ravel(), F, rtol=1e-12, atol=1e-12) and np.allclose(Jm, J, rtol=1e-10, atol=1e-10)
    lifted = ShootingEvaluator(ev)
    Fl = lifted.values(lifted.lift(z, w, None), w)
    assert np.allclose(Fl[:F.size], F, rtol=1e-12, atol=1e-12) and np.all(Fl[F.size:] == 0.0)


@pytest.mark.parametrize("strategy", [None, Direct(), Pointwise()])
@pytest.mark.parametrize("time_scaling", [False, True])
def test_the_analytic_optimum_is_reached_with_no_violation_anywhere(strategy, time_scaling):
    """x(T) = 1 + √2 (analytic, above); the constraint holds on verify()'s dense grid to SLSQP's own
    constraint tolerance (1e-9), with no margin: no continuation could do better than that."""
    sol = solve(thrust(), ControlGrid(p=4, time_scaling=time_scaling), strategy)
    assert sol.success, sol.message
    assert sol.cost == pytest.approx(-1.0 - np.sqrt(2.0), rel=1e-8)
    assert sol.verification.constraints["disc"].max <= 1e-9


def test_orbit_raising_reaches_the_independent_collocation_value():
    """The zoo's orbit raising on 20 equal intervals with its terminal conditions as NLP constraints:
    the re-simulated CasADi + IPOPT Radau value of the same parameterization (zoo_reference.json,
    converged to 1e-7 in the mesh), to 1e-7 relative."""
    ref = json.loads(REFERENCE.read_text())["problems"]["orbit-raising"]["resimulated_cost"]
    entry = zoo.get("orbit-raising")
    sol = solve(entry.problem(), ControlGrid(p=entry.P, time_scaling=False), "direct")
    assert sol.success, sol.message
    assert sol.cost == pytest.approx(ref, rel=1e-7)
    assert sol.max_violation <= 1e-9


def test_a_piecewise_linear_control_meets_a_convex_constraint_between_its_nodes():
    """With family="linear" the disc u1² + u2² ≤ 1 holds between the nodes because it holds at them (the
    chord of a convex set stays inside): the same analytic optimum 1 + √2, verified on the dense grid."""
    sol = solve(thrust(), ControlGrid(p=4, family="linear"), "direct")
    assert sol.success, sol.message
    assert sol.cost == pytest.approx(-1.0 - np.sqrt(2.0), rel=1e-8)
    assert sol.verification.constraints["disc"].max <= 1e-9


def test_direct_names_the_constraints_it_cannot_impose():
    quartic = thrust(path=[PathConstraint("quartic", lambda t, x, u, p: u[0] ** 4 + u[1] ** 4 - 1.0)])
    with pytest.raises(OptionsError, match=r"\['quartic'\].*'pointwise'"):
        solve(quartic, ControlGrid(p=4, family="linear"), "direct")        # not quadratic: continuous there
    with pytest.raises(OptionsError, match=r"\['bryson'\]"):
        solve(thrust(path=[PathConstraint("bryson", lambda t, x, u, p: x[0] - 1.1)]), ControlGrid(p=4), "direct")
