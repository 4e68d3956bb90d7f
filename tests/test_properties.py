"""Property tests on random small problems (issue 10; hypothesis, few examples each).

* Time scaling with equal fixed durations θ_k = T gives the same functionals as
  time scaling off: the same RK steps in t, so equal to round-off.
* A random LQ problem whose optimum over piecewise-constant controls is known by
  construction — the sampled-data problem discretized exactly (Van Loan's matrix
  exponential for the integral cost with its cross term) and solved by the discrete
  Riccati recursion, written here independently of cpet's sweep — is recovered by
  solve() to relative 1e-7.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from cpet.examples.lq import sampled_data_optimum

from cpet import ControlGrid, Direct, Evaluator, Problem, solve

FEW = settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow], database=None, derandomize=True)

seeds = st.integers(0, 2 ** 32 - 1)


def random_lq(seed: int):
    """Random A (entries in [-1, 1]), B, Q ≻ 0, R ≻ 0, S ⪰ 0, x0, T for 2 states and 1 control."""
    rng = np.random.default_rng(seed)
    n, m = 2, 1
    A = rng.uniform(-1, 1, (n, n))
    B = rng.uniform(-1, 1, (n, m))
    L = rng.uniform(-1, 1, (n, n))
    Q = L @ L.T + 0.1 * np.eye(n)
    R = np.array([[rng.uniform(0.1, 1.0)]])
    K = rng.uniform(-1, 1, (n, n))
    S = K @ K.T
    x0 = rng.uniform(-1, 1, n)
    T = float(rng.uniform(0.5, 2.0))
    return A, B, Q, R, S, x0, T


def lq_problem(A, B, Q, R, S, x0, T) -> Problem:
    return Problem(
        states=2, controls=1, dynamics=lambda t, x, u, p: A @ x + B @ u, x0=x0, T=T,
        running_cost=lambda t, x, u, p: x @ Q @ x + u @ R @ u, terminal_cost=lambda T_, x, p: x @ S @ x, name="random-lq",
    )


def nonlinear_problem(seed: int, free_T: bool) -> Problem:
    """A random nonlinear problem with a path constraint and a parameter (fixed or free horizon)."""
    rng = np.random.default_rng(seed)
    a, b, c = rng.uniform(-1, 1, 3)
    T = float(rng.uniform(0.5, 2.0))
    return Problem(
        states=2, controls=1, params=["k"], param_bounds=(0.5, 2.0),
        dynamics=lambda t, x, u, p: [x[1], a * np.sin(x[0]) + p[0] * u[0] - b * x[1] * x[1]],
        x0=rng.uniform(-1, 1, 2), T=(T, 2 * T) if free_T else T, control_bounds=(-1, 1),
        running_cost=lambda t, x, u, p: x[0] ** 2 + c * c * u[0] ** 2 + np.cos(t) * x[1],
        terminal_cost=lambda T_, x, p: x[0] * x[1] + T_,
        name="random-nonlinear",
    )


@FEW
@given(seed=seeds, p=st.integers(1, 5), free_T=st.booleans(), data=st.data())
def test_equal_fixed_durations_equal_time_scaling_off(seed, p, free_T, data):
    pb = nonlinear_problem(seed, free_T)
    steps = data.draw(st.integers(2, 6))
    off = ControlGrid(p=p, time_scaling=False, steps=steps).layout(pb)
    on = ControlGrid(p=p, time_scaling=True, steps=steps).layout(pb)
    rng = np.random.default_rng(seed + 1)
    sigma = rng.uniform(-1, 1, off.slices["sigma"].stop)
    k = rng.uniform(0.5, 2.0, 1)
    T = float(rng.uniform(*pb.T_bounds)) if free_T else pb.T
    z_off = np.concatenate([sigma, [T] if free_T else [], k])
    z_on = np.concatenate([sigma, np.full(p, T), k])
    assert z_off.size == off.n and z_on.size == on.n
    F_off = dict(zip(Direct().functionals(off).output_names, Evaluator(Direct().functionals(off)).values(z_off)))
    F_on = dict(zip(Direct().functionals(on).output_names, Evaluator(Direct().functionals(on)).values(z_on)))
    common = sorted(set(F_off) & set(F_on))
    cost = Direct().functionals(off).output_names[0]
    assert cost in common
    for name in common:
        # same RK steps in t (θ_k/p/steps = T/p/steps): equal to round-off, 1e-12 relative
        assert abs(F_on[name] - F_off[name]) <= 1e-12 * max(1.0, abs(F_off[name])), name
    # the comparison is sensitive: unequal durations with the same total change the cost
    z_on[off.slices["sigma"].stop] *= 1.5
    moved = Evaluator(Direct().functionals(on)).values(z_on)[0]
    assert moved != F_on[cost]


@FEW
@given(seed=seeds, p=st.integers(2, 6))
def test_random_lq_recovers_the_sampled_data_optimum(seed, p):
    data = random_lq(seed)
    expected = sampled_data_optimum(*data, p)
    # steps: 20 RK4 steps per interval; the RK4 error on these T ≤ 2, |A| ≤ 1 problems is ~1e-10 relative
    sol = solve(lq_problem(*data), ControlGrid(p=p, time_scaling=False, steps=20))
    assert sol.success, sol.message
    assert abs(sol.cost / expected - 1) < 1e-7, (sol.cost, expected)
