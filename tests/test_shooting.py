"""Multiple shooting: the lifted functionals against single shooting and finite differences, the
same optima as single shooting, the formulation's choice and its errors."""

import numpy as np
import pytest

from cpet import ControlGrid, OptionsError, PathConstraint, Problem, Waypoint, solve, zoo
from cpet.evaluate import Evaluator
from cpet.nlp import IPOPT, SLSQP
from cpet.shooting import MultipleShooting, ShootingEvaluator, formulated
from cpet.solution import Status
from cpet.strategies import Direct, ExactPenalty, Pointwise


def cart():
    """The README's cart: rest to rest over 1 m in 2 s, least ∫u², speed ≤ 0.7 at every instant."""
    return Problem(states=["position", "speed"], controls=["force"], dynamics=lambda t, x, u, p: [x[1], u[0]],
                   x0=[0.0, 0.0], T=2.0, control_bounds=(-5.0, 5.0), running_cost=lambda t, x, u, p: u[0] ** 2,
                   terminal={"position": 1.0, "speed": 0.0},
                   path=[PathConstraint("speed_limit", lambda t, x, u, p: x[1] - 0.7)], name="cart")


def unstable(a=2.0, T=3.0, x0=1.0):
    """x' = a x + u, x(0) = x0, x(T) = 0, least ∫u² (an unstable plant driven to the origin)."""
    return Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, q: [a * x[0] + u[0]], x0=[x0], T=T,
                   running_cost=lambda t, x, u, q: u[0] ** 2, terminal={"x": 0.0}, name="unstable")


def unstable_optimum(a=2.0, T=3.0, x0=1.0, p=30) -> float:
    """The least ∫u² over p equal piecewise-constant intervals: a minimum-norm problem.

    x(T) = e^{aT} x0 + Σ_k b_k u_k with b_k = ∫_{τ_k}^{τ_{k+1}} e^{a(T−s)} ds, and the cost is
    h Σ u_k², so the optimum is (e^{aT} x0)² / Σ_k (b_k² / h)."""
    h = T / p
    k = np.arange(p)
    b = (np.exp(a * (T - k * h)) - np.exp(a * (T - (k + 1) * h))) / a
    return float((np.exp(a * T) * x0) ** 2 / np.sum(b ** 2 / h))


def _evaluators(problem, grid, strategy):
    layout = grid.layout(problem, strategy.n_extra)
    base = Evaluator(strategy.functionals(layout))
    return layout, base, ShootingEvaluator(base)


@pytest.mark.parametrize("strategy, time_scaling", [(Pointwise(), True), (ExactPenalty(), False)])
def test_lifted_functionals_equal_single_shooting_where_continuity_holds(strategy, time_scaling):
    """At ζ = lift(z) the lifted F equals the single-shooting F (same RK steps, summed in another order:
    1e-12 relative) and every continuity residual is 0; its Jacobian agrees with central differences
    (error O(h²) at h = 1e-6)."""
    grid = ControlGrid(p=5, time_scaling=time_scaling)
    layout, base, lifted = _evaluators(cart(), grid, strategy)
    rng = np.random.default_rng(7)
    lo, hi = layout.bounds()
    z = np.clip(rng.uniform(-2.0, 2.0, layout.n), lo, hi)
    z[layout.slices["theta"]] = rng.uniform(1.5, 2.5, grid.p) if time_scaling else z[layout.slices["theta"]]
    w = rng.uniform(0.5, 1.5, base.fs.n_w)
    zeta = lifted.lift(z, w, None)
    F, Fl = base.values(z, w), lifted.values(zeta, w)
    assert Fl.size == F.size + lifted.n_lift == F.size + cart().n * (grid.p - 1)
    assert np.allclose(Fl[:F.size], F, rtol=1e-12, atol=1e-12 * np.abs(F).max())
    assert np.all(Fl[F.size:] == 0.0)
    zeta = zeta + rng.uniform(-0.1, 0.1, zeta.size) * (np.arange(zeta.size) >= layout.n)   # continuity broken
    _, J = lifted.values_and_jacobian(zeta, w)
    h = 1e-6
    fd = np.column_stack([(lifted.values(zeta + h * e, w) - lifted.values(zeta - h * e, w)) / (2 * h)
                          for e in np.eye(zeta.size)])
    assert np.allclose(J, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())


def test_the_jacobian_is_block_sparse():
    """A continuity row of interval k reads that interval's start states X_k, its control σ_k and its own
    X_{k+1} only (p = 8 equal intervals, so no switching time is a decision): at most n + r + 1 = 4
    entries, where every row of single shooting's terminal conditions reads every control."""
    grid = ControlGrid(p=8, time_scaling=False)
    _, base, lifted = _evaluators(cart(), grid, Pointwise())
    J = lifted.jacobian_function().sparsity_out(1)
    starts = J.get_crs()[0]
    per_row = [starts[i + 1] - starts[i] for i in range(J.size1() - lifted.n_lift, J.size1())]
    assert max(per_row) == 2 + 1 + 1, per_row
    single = base._c.fun_jac().sparsity_out(1).get_crs()[0]
    assert max(single[i + 1] - single[i] for i in range(len(single) - 1)) >= 8


@pytest.mark.parametrize("nlp", [IPOPT(), SLSQP()])
def test_multiple_shooting_reaches_the_minimum_norm_optimum_of_an_unstable_plant(nlp):
    """x' = 2x + u over 3 s on 30 equal intervals: the closed-form discrete optimum (``unstable_optimum``;
    RK4's error at 20 steps per interval is below 1e-8 relative, the tolerance)."""
    sol = solve(unstable(), ControlGrid(p=30, time_scaling=False), nlp=nlp, formulation="multiple-shooting",
                starts="single")
    assert sol.status is Status.SUCCESS, sol.message
    assert sol.cost == pytest.approx(unstable_optimum(), rel=1e-8)
    assert sol.nlp.endswith("multiple shooting")


@pytest.mark.parametrize("name", ["bryson-denham", "van-der-pol-state"])
def test_pointwise_on_ipopt_reaches_the_single_shooting_value(name):
    """The pointwise strategy on IPOPT, equal intervals: the same verified cost in both formulations
    (1e-6 relative: IPOPT's tolerance on two NLPs with the same solution), SUCCESS both times."""
    entry = zoo.get(name)
    grid = ControlGrid(p=entry.P, time_scaling=False)
    single = solve(entry.problem(), grid, "pointwise", nlp="ipopt", formulation="single-shooting", starts="single")
    multiple = solve(entry.problem(), grid, "pointwise", nlp="ipopt", formulation="multiple-shooting", starts="single")
    assert single.status is Status.SUCCESS and multiple.status is Status.SUCCESS, (single.message, multiple.message)
    assert multiple.cost == pytest.approx(single.cost, rel=1e-6)


def test_waypoints_are_read_at_the_lifted_boundary_states():
    """A waypoint x(1) = 0.5 of the cart (its boundary state is a decision of the lifted NLP): the same
    verified cost as single shooting (1e-6 relative) and the waypoint met."""
    pb = Problem(states=["position", "speed"], controls=["force"], dynamics=lambda t, x, u, p: [x[1], u[0]],
                 x0=[0.0, 0.0], T=2.0, control_bounds=(-5.0, 5.0), running_cost=lambda t, x, u, p: u[0] ** 2,
                 terminal={"position": 1.0, "speed": 0.0}, waypoints=[Waypoint("mid", 1.0, states={"position": 0.3})],
                 name="cart-waypoint")
    grid = ControlGrid(p=8, time_scaling=False)
    single = solve(pb, grid, nlp="ipopt", formulation="single-shooting", starts="single")
    multiple = solve(pb, grid, nlp="ipopt", formulation="multiple-shooting", starts="single")
    assert multiple.status is Status.SUCCESS, multiple.message
    assert multiple.cost == pytest.approx(single.cost, rel=1e-6)
    assert multiple.evaluate(1.0)["x"][0, 0] == pytest.approx(0.3, abs=1e-6)


def test_auto_lifts_every_nlp_of_pointwise_on_ipopt_with_equal_intervals_and_others_on_need():
    equal, scaled = ControlGrid(p=4, time_scaling=False), ControlGrid(p=4)
    assert formulated(IPOPT(), "auto", Pointwise(), equal).when == "always"
    for backend_, strategy, grid in ((IPOPT(), ExactPenalty(), equal), (IPOPT(), Direct(), equal),
                                     (IPOPT(), Pointwise(), scaled), (SLSQP(), Pointwise(), equal)):
        chosen = formulated(backend_, "auto", strategy, grid)
        assert chosen.when == "non-finite" and chosen.inner is backend_ and chosen.name == backend_.name
    assert isinstance(formulated(SLSQP(), "multiple-shooting"), MultipleShooting)
    assert isinstance(formulated(IPOPT(), "single-shooting"), IPOPT)
    wrapped = MultipleShooting(IPOPT(tol=1e-7))
    assert formulated(wrapped, "auto") is wrapped and wrapped.settings()["tol"] == 1e-7


def test_auto_lifts_an_nlp_that_single_shooting_cannot_start():
    """The Goddard rocket from the default guess: the single-shooting sweep runs away (NaN), so single shooting
    stops at its start; "auto" lifts that NLP and SLSQP reaches the COPS 3.0 optimum h(T) = 1.01283
    (zoo.get("goddard").published; 1e-4 relative: 20 piecewise-constant intervals, the published value's
    6 digits)."""
    entry = zoo.get("goddard")
    grid = ControlGrid(p=entry.P, time_scaling=False)
    single = solve(entry.problem(), grid, formulation="single-shooting", starts="single")
    assert single.status is Status.NUMERICAL
    sol = solve(entry.problem(), grid, starts="single")
    assert sol.status is Status.SUCCESS and sol.nlp == "slsqp"
    assert "multiple shooting (the single-shooting functionals are NaN or inf at the start" in sol.message
    assert sol.cost == pytest.approx(entry.published, rel=1e-4)


def test_a_bad_when_names_the_field():
    with pytest.raises(OptionsError, match=r"MultipleShooting.when: got 'sometimes'"):
        MultipleShooting(SLSQP(), when="sometimes")


@pytest.mark.parametrize("value, match", [("multi", r"formulation: got 'multi'"), (None, r"formulation: got None")])
def test_a_bad_formulation_names_the_field(value, match):
    with pytest.raises(OptionsError, match=match):
        solve(cart(), ControlGrid(p=4), formulation=value)


def test_single_shooting_cannot_wrap_a_multiple_shooting_backend():
    with pytest.raises(OptionsError, match=r"'single-shooting' with a MultipleShooting backend"):
        formulated(MultipleShooting(), "single-shooting")
    with pytest.raises(OptionsError, match=r"MultipleShooting.inner"):
        MultipleShooting(inner="ipopt")
