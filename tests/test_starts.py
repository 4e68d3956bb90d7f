"""The start pipeline of solve() and the status rules: what a Solution says is what was proven.

Known answers: the double integrator x'' = u, x(0) = (0, 0), x(1) = (1, 0), min ∫u² dt has the
continuous optimum 12 (u = 6 − 12t); over controls piecewise constant on p equal intervals the
optimum is 12 p²/(p² − 1) (the sampled-data problem, solved here by hand: the optimal σ_k are
samples of the continuous optimum's interval averages scaled by p²/(p² − 1)).  Time scaling may go
lower, never below 12.
"""

from __future__ import annotations

import numpy as np
import pytest

import cpet
from cpet import ControlGrid, NLPStatus, PathConstraint, Problem, Status, solve, zoo
from cpet.cli.progress import format_step
from cpet.starts import Starts, starts_from


def double_integrator(u_max: float | None = None) -> Problem:
    return Problem(states=["x", "v"], controls=["u"], dynamics=lambda t, x, u, p: [x[1], u[0]], x0=[0.0, 0.0],
                   T=1.0, control_bounds=None if u_max is None else (-u_max, u_max),
                   running_cost=lambda t, x, u, p: u[0] ** 2, terminal={"x": 1.0, "v": 0.0}, name="double-integrator")


@pytest.mark.parametrize("p", [10, 20, 40])
@pytest.mark.parametrize("u_max", [None, 10.0], ids=["unbounded", "bounded"])
def test_double_integrator_solves_with_defaults(p, u_max):
    """From u ≡ 0 every duration derivative vanishes (nothing moves whatever θ is); the pipeline's
    equal-interval start and the warm start from it reach the optimum anyway."""
    sol = solve(double_integrator(u_max), ControlGrid(p=p))
    assert sol.success, sol.message
    assert sol.max_violation <= 1e-6 and sol.terminal_error <= 1e-6
    equal_optimum = 12 * p * p / (p * p - 1)                  # by hand, module docstring
    assert 12 - 1e-9 <= sol.cost <= equal_optimum * (1 + 1e-6)
    assert {s.label for s in sol.starts} >= {"cold", "equal", "warm"} and sum(s.chosen for s in sol.starts) == 1


def test_a_time_scaled_answer_is_never_worse_than_the_equal_interval_one():
    from cpet.zoo import get

    entry = get("bryson-denham")
    sol = solve(entry.problem(), ControlGrid(p=entry.P))
    equal = next(s for s in sol.starts if s.label == "equal")
    assert sol.success and sol.cost <= equal.cost * (1 + 1e-9)
    assert sol.cost >= entry.published * (1 - 1e-9)             # the continuous optimum 4 (Bryson & Ho, by hand)


def test_starts_options():
    assert starts_from(None) == Starts()
    assert starts_from("single") == Starts(equal=False, warm=False, fallback=False, polish=False)
    assert starts_from(3).random == 3
    with pytest.raises(cpet.OptionsError, match=r"starts: got 'all'"):
        starts_from("all")
    with pytest.raises(cpet.OptionsError, match=r"Starts.random: got -1"):
        Starts(random=-1)
    with pytest.raises(cpet.OptionsError, match="no start is left"):
        Starts(cold=False, equal=False)
    with pytest.raises(cpet.OptionsError, match=r"Starts.polish: got 'yes'; give True or False"):
        Starts(polish="yes")
    with pytest.raises(cpet.OptionsError, match=r"Starts.warm: got 1; give True or False"):
        Starts(warm=1)


def test_single_start_and_random_starts_are_recorded():
    pb = double_integrator(10.0)
    single = solve(pb, ControlGrid(p=6), starts="single")
    assert single.starts == () and single.status is Status.NLP_FAILED      # u ≡ 0, θ free: SLSQP cannot move
    more = solve(pb, ControlGrid(p=6), starts=Starts(random=2, seed=1))
    labels = [s.label for s in more.starts]
    assert labels[:3] == ["cold", "equal", "warm"] and labels[-2:] == ["random-1", "random-2"]
    assert more.success and any(step.label == "warm" for step in more.outer) is (more.starts[2].chosen)


def test_fallback_start_from_the_least_violating_constant():
    """The zoo's hanging chain from slope 0: the length's derivative d√(1 + u²)/du vanishes there, the NLP
    cannot move; the pipeline starts again from the constant slope that violates the end conditions least,
    and reaches the independent collocation value of the same 20 intervals (zoo_reference.json, 1e-6)."""
    import json
    from pathlib import Path

    from cpet.guess import pick_constant
    from cpet.zoo import get

    entry = get("hanging-chain")
    c, merit = pick_constant(entry.problem())
    assert c[0] != 0.0 and merit < 3.0                     # 3: the end conditions' violation at slope 0
    sol = solve(entry.problem(), ControlGrid(p=entry.P))
    stored = Path(__file__).parents[1] / "benchmarks" / "results" / "zoo_reference.json"
    ref = json.loads(stored.read_text())["problems"]["hanging-chain"]["resimulated_cost"]
    assert sol.success and sol.cost == pytest.approx(ref, rel=1e-6)
    assert [s.label for s in sol.starts if s.chosen][0].startswith("guess-")


# -- the status rules ----------------------------------------------------------------------------------
def _cheap_nlp(maxiter):
    return cpet.SLSQP(maxiter=maxiter)


def _decay(p: int = 5):
    """x' = u − x, x(0) = 1, min ∫_0^1 x² + u² dt: no constraint at all, every point verifies."""
    return Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [u[0] - x[0]], x0=[1.0], T=1.0,
                   running_cost=lambda t, x, u, p: x[0] ** 2 + u[0] ** 2)


def _decay_sampled_optimum(p: int, T: float = 1.0) -> float:
    """The optimum of ``_decay`` over controls constant on p equal intervals, by hand: with u_k on an
    interval of length h, x_{k+1} = e^{-h} x_k + (1 − e^{-h}) u_k, and the interval's cost is
    x_k² (1 − e^{-2h})/2 + 2 x_k u_k [(1 − e^{-h}) − (1 − e^{-2h})/2] + u_k² [h − 2(1 − e^{-h}) + (1 − e^{-2h})/2 + h]
    (closed-form integrals of the exact solution): a quadratic in u solved by one linear system."""
    h = T / p
    a, b = np.exp(-h), 1 - np.exp(-h)
    cxx, cxu = (1 - a * a) / 2, 2 * (b - (1 - a * a) / 2)
    cuu = h - 2 * b + (1 - a * a) / 2 + h
    s = a ** np.arange(p)                                    # x = s·x0 + M u, x0 = 1
    M = np.array([[a ** (k - 1 - j) * b if j < k else 0.0 for j in range(p)] for k in range(p)])
    Q = cxx * M.T @ M + 0.5 * cxu * (M + M.T) + cuu * np.eye(p)
    q = 2 * cxx * M.T @ s + cxu * s
    u = np.linalg.solve(2 * Q, -q)
    return float(u @ Q @ u + q @ u + cxx * s @ s)


def test_feasible_not_success_when_the_nlp_did_not_converge():
    """SLSQP stopped after one iteration has not converged: FEASIBLE (one start, no polish)."""
    pb = _decay()
    sol = solve(pb, ControlGrid(p=5, time_scaling=False), nlp=_cheap_nlp(1), starts="single")
    assert sol.status is Status.FEASIBLE and not sol.success
    assert sol.outer[-1].nlp_status is NLPStatus.MAX_ITER and "Iteration limit" in sol.message
    done = solve(pb, ControlGrid(p=5, time_scaling=False))
    assert done.status is Status.SUCCESS and done.outer[-1].nlp_status is NLPStatus.CONVERGED


def test_polish_continues_a_start_stopped_at_the_iteration_limit():
    """SLSQP stopped after one iteration (FEASIBLE): the polish start continues from that point with IPOPT
    and the exact Hessian, converges to the sampled-data optimum and is chosen; ``Starts(polish=False)``
    keeps the FEASIBLE start."""
    grid = ControlGrid(p=5, time_scaling=False)
    reference = _decay_sampled_optimum(5)                    # 0.38634441279434 by hand (_decay_sampled_optimum)
    sol = solve(_decay(), grid, nlp=_cheap_nlp(1))
    assert [(s.label, s.status) for s in sol.starts] == [("single", "FEASIBLE"), ("polish", "SUCCESS")]
    assert sol.starts[1].chosen and sol.status is Status.SUCCESS and sol.nlp == "ipopt"
    assert "continued from start single [start polish, best of 2]" in sol.message
    assert sol.starts[0].cost > reference * (1 + 1e-4)        # the stopped start is measurably above
    assert sol.cost == pytest.approx(reference, rel=1e-9)     # RK4 on 5 intervals: 1e-13 measured
    assert {step.label for step in sol.outer} == {"polish"}
    assert format_step("decay", "direct", sol.outer[0].as_row()).startswith("decay · start polish · direct · step 1")
    off = solve(_decay(), grid, nlp=_cheap_nlp(1), starts=Starts(polish=False))
    assert off.status is Status.FEASIBLE and off.starts == ()


def test_polish_does_not_run_when_the_best_start_succeeded():
    """A SUCCESS winner is returned as it is: no polish start is recorded or run (one NLP solve per start)."""
    sol = solve(_decay(), ControlGrid(p=5, time_scaling=False))
    assert sol.status is Status.SUCCESS and sol.starts == () and sol.nlp == "slsqp"
    assert sol.cost == pytest.approx(_decay_sampled_optimum(5), rel=1e-9)
    scaled = solve(double_integrator(), ControlGrid(p=4))
    assert scaled.success and [s.label for s in scaled.starts] == ["cold", "equal", "warm"]


@pytest.mark.parametrize("status, nit, backend_, repeats", [
    (NLPStatus.ACCEPTABLE, 40, "ipopt", True), (NLPStatus.FAILED, 40, "ipopt", True),
    (NLPStatus.MAX_ITER, 1000, "ipopt", False), (NLPStatus.MAX_ITER, 100, "ipopt", True),
    (NLPStatus.ACCEPTABLE, 40, "ipopt-limited-memory", False), (NLPStatus.ACCEPTABLE, 40, "ipopt-lifted", True),
    (NLPStatus.MAX_ITER, 2000, "slsqp", False)])
def test_polish_is_skipped_where_it_would_repeat_the_start(status, nit, backend_, repeats):
    """The polish brings IPOPT with the exact Hessian and a 3000-iteration limit: after a start that ran on
    exactly that solver and stopped other than at IPOPT's own limit (1000; 100 is a resume's cap) it
    would repeat that stop."""
    from types import SimpleNamespace

    from cpet.nlp import IPOPT, SLSQP
    from cpet.shooting import MultipleShooting
    from cpet.starts import _polish_repeats

    backends = {"ipopt": IPOPT(), "ipopt-limited-memory": IPOPT(hessian="limited-memory"),
                "ipopt-lifted": MultipleShooting(IPOPT()), "slsqp": SLSQP()}
    start = SimpleNamespace(z=np.zeros(21), outer=(SimpleNamespace(nlp_status=status, nit=nit),))
    assert _polish_repeats(backends[backend_], start) is repeats


def test_polish_leaves_a_start_whose_outer_budget_ended_after_converged_solves():
    """Algorithm 5.1 as printed, three outer steps: every NLP converged, the point verifies, Step 4 has not
    exited — FEASIBLE because of the outer budget, not the NLP, so no polish start runs."""
    pb = Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [u[0]], x0=[0.0], T=1.0,
                 control_bounds=(-2, 2), running_cost=lambda t, x, u, p: (x[0] - 1.0) ** 2 + 0.1 * u[0] ** 2,
                 path=[PathConstraint("cap", lambda t, x, u, p: x[0] - 0.5)])
    sol = solve(pb, ControlGrid(p=4, time_scaling=False), cpet.ExactPenalty(rule="printed", max_outer=3))
    assert sol.status is Status.FEASIBLE and "outer budget ended" in sol.message
    assert all(step.nlp_status is NLPStatus.CONVERGED for step in sol.outer)
    assert sol.starts == () and sol.nlp == "slsqp"


def test_a_continuation_whose_last_nlp_did_not_converge_is_feasible_not_success():
    pb = Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [u[0]], x0=[0.0], T=1.0,
                 control_bounds=(-2, 2), running_cost=lambda t, x, u, p: (x[0] - 1.0) ** 2 + 0.1 * u[0] ** 2,
                 path=[PathConstraint("cap", lambda t, x, u, p: x[0] - 0.5)])
    sol = solve(pb, ControlGrid(p=4, time_scaling=False), cpet.ExactPenalty(max_outer=3), nlp=_cheap_nlp(2),
                starts="single")
    assert sol.status in (Status.FEASIBLE, Status.INFEASIBLE, Status.MAX_ITER, Status.NLP_FAILED)
    assert not sol.success                                   # no NLP converged: never SUCCESS
    good = solve(pb, ControlGrid(p=4, time_scaling=False), cpet.ExactPenalty())
    assert good.success and good.outer[-1].nlp_status is NLPStatus.CONVERGED


def test_verify_failed_when_a_converged_nlp_misses_between_grid_points():
    """One RK4 step per interval: the NLP converges on its grid, the DOP853 re-simulation misses
    x(1) = 3 of x' = x·u by the RK error (1.6e-3, measured); with Direct's defect correction
    switched off that is VERIFY_FAILED, with it (the default) the targets move and it succeeds."""
    from cpet.strategies import Direct

    pb = Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [x[0] * u[0]], x0=[1.0], T=1.0,
                 running_cost=lambda t, x, u, p: u[0] ** 2, terminal={"x": 3.0})
    sol = solve(pb, ControlGrid(p=2, time_scaling=False, steps=1), Direct(max_corrections=0))
    assert sol.status is Status.VERIFY_FAILED and "terminal[x] violated" in sol.message
    fixed = solve(pb, ControlGrid(p=2, time_scaling=False, steps=1))
    assert fixed.success and fixed.terminal_error <= 1e-6     # the defect correction moves the grid's target


def test_infeasible_says_least_violation_only_after_a_converged_phase():
    pb = Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [u[0]], x0=[0.0], T=1.0,
                 control_bounds=(-1, 1), running_cost=lambda t, x, u, p: u[0] ** 2,
                 path=[PathConstraint("ahead", lambda t, x, u, p: t + 1.5 - x[0])])
    sol = solve(pb, ControlGrid(p=4), cpet.Penalty(max_outer=3), starts="single")
    assert sol.status is Status.INFEASIBLE
    phased = any(step.action is not None and step.action.value == "least-violation" for step in sol.outer)
    assert ("a least-violation phase converged" in sol.message) == phased
    if not phased:
        assert "not a proven minimum" in sol.message


def test_summary_prints_the_problems_horizon():
    sol = solve(double_integrator(), ControlGrid(p=4))
    line = sol.summary().splitlines()[2]
    assert "T 1 " in line + " " and "achieved" not in line
    bent = sol.with_(verification=sol.verification.__class__(**{**sol.verification.__dict__, "horizon_violation": 0.015}),
                     switching_times=np.append(sol.switching_times[:-1], 1.015))
    assert "(achieved 1.015: horizon violated by 0.015)" in bent.summary()


def test_an_interrupt_ends_the_pipeline():
    """Ctrl-C in the first start: the pipeline runs no further start and reports INTERRUPTED."""
    calls = []

    def stop(step):
        calls.append(step.label)
        raise KeyboardInterrupt

    sol = solve(double_integrator(), ControlGrid(p=4), callback=stop, starts=Starts(parallel=False))
    assert sol.status is Status.INTERRUPTED and calls == ["cold"]


def test_an_interrupt_beside_the_cold_start_ends_it_too():
    """Starts.parallel: a KeyboardInterrupt in the equal-interval start (this thread) ends the cold start
    running beside it (its next evaluation raises, ``interrupts.fire``); no warm start follows.
    bryson-denham's cold start (thousands of SLSQP iterations) is still running when the equal start's
    first outer step (about 180) ends."""
    calls = []

    def stop(step):
        calls.append(step.label)
        if step.label == "equal":
            raise KeyboardInterrupt

    sol = solve(zoo.get("bryson-denham").problem(), ControlGrid(p=20), callback=stop)
    assert sol.status is Status.INTERRUPTED
    assert [(r.label, r.status) for r in sol.starts] == [("cold", "INTERRUPTED"), ("equal", "INTERRUPTED")]
    assert "warm" not in calls


def test_a_verified_decision_vector_guess_is_not_left_for_a_worse_point():
    """bryson-denham at p = 6 from the time-scaled optimum of CasADi's collocation of the same
    parameterization (benchmarks/zoo_reference.py, P = 6, two Radau elements per interval,
    re-simulated 4.1249996): σ and θ below, a decision vector of the time-scaled layout.  The
    equal-interval start reads it as its control u(t); the cold start's continuation leaves it
    (4.2923), the warm start ends at 4.1667; the from-guess start, the exact penalty's warm()
    from the vector, keeps the pipeline at the guess's own verified cost (to 1e-6)."""
    from cpet import zoo
    from cpet.verify import verify

    pb = zoo.get("bryson-denham").problem()
    grid = ControlGrid(p=6)
    z = np.array([-5.25, -3.5, -1.75, 0.0, -2.5, -5.0, 4 / 7, 4 / 7, 4 / 7, 94 / 35, 0.8, 0.8])
    own = verify(pb, grid.layout(pb, 0), z)
    assert own.feasible(1e-6)
    sol = solve(pb, grid, guess=z)
    assert sol.success
    assert sol.cost <= own.cost + 1e-6 * abs(own.cost)
    assert sol.cost == pytest.approx(4.1249996, rel=1e-6)       # CasADi's re-simulated value
    assert next(r.label for r in sol.starts if r.chosen) == "from-guess"


def test_a_pipeline_with_no_start_for_its_grid_is_a_clear_error():
    """Starts(cold=False) keeps only the equal-interval start, which needs time scaling: on equal
    intervals nothing would run."""
    from cpet import OptionsError, zoo

    entry = zoo.get("hull-parameter")
    with pytest.raises(OptionsError, match=r"starts: no start applies to this grid"):
        solve(entry.problem(), ControlGrid(p=entry.P, time_scaling=False), starts=Starts(cold=False))


def test_parallel_pipeline_runs_the_cold_start_beside_and_returns_the_sequential_solution():
    # Starts.parallel: the cold start in a second thread while equal and warm run in this one.  The
    # reference is the same pipeline in sequence: the Solution must be the same bit for bit (z, cost,
    # iterations, the start records in plan order), and every cold step must come from the other thread.
    import threading

    problem = zoo.get("van-der-pol").problem()
    grid = ControlGrid(p=20)
    threads: dict = {}

    def where(step):
        threads.setdefault(step.label, set()).add(threading.current_thread().name)

    sequential = solve(problem, grid, starts=Starts(parallel=False))
    parallel = solve(problem, grid, starts=Starts(parallel=True), callback=where)
    assert threads["cold"] == {"cpet-cold-start"} and threads["equal"] == {threading.main_thread().name}
    assert np.array_equal(parallel.z, sequential.z) and parallel.cost == sequential.cost
    assert (parallel.status, parallel.nit, parallel.nfev, parallel.njev) == (sequential.status, sequential.nit,
                                                                           sequential.nfev, sequential.njev)
    assert [(r.label, r.status, r.cost, r.chosen) for r in parallel.starts] == \
        [(r.label, r.status, r.cost, r.chosen) for r in sequential.starts]


def test_parallel_is_a_switch():
    with pytest.raises(cpet.OptionsError, match="Starts.parallel"):
        Starts(parallel="yes")
