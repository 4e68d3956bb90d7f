"""The epigraph-first maxmin pipeline: the grid-point epigraph on IPOPT (exact Hessian), Algorithm 3.1
confirmed around its control, against the analytic tube and the stored robot record."""

import time

import pytest

from cpet import ControlGrid, OptionsError, Problem
from cpet.maxmin import Clearance, MaxMin, MaxminPlan, ViolationAvoidance, confirm_bisection, grid_epigraph


def tube():
    """The tube of test_maxmin.py: x' = u, |u| ≤ 1, x(0) = 0, x(2) = 1, clearances x − a(t), b(t) − x with
    a, b = t/2 ∓ w(t), w = 1 − t/4; the centre x = t/2 is reachable, so δ* = w(2) = 0.5 (analytic)."""
    pb = Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [u[0]], x0=[0.0], T=2.0,
                 control_bounds=(-1.0, 1.0), terminal={"x": 1.0}, name="tube")
    w = lambda t: 1.0 - 0.25 * t  # noqa: E731
    return MaxMin(pb, [Clearance("lower", lambda t, x, u, p: x[0] - (0.5 * t - w(t))),
                       Clearance("upper", lambda t, x, u, p: (0.5 * t + w(t)) - x[0])], delta_bounds=(-5, 5))


def test_grid_epigraph_then_confirmed_bisection_on_tube():
    """δ* = 0.5 analytic (tube docstring); the confirmed bracket holds it within the bisection's rtol 1e-5."""
    mm, grid = tube(), ControlGrid(p=4)
    g = grid_epigraph(mm, grid, 0.0)
    assert g.success, g.ipopt
    assert g.delta == pytest.approx(0.5, rel=1e-5)                # analytic δ* = 0.5, re-simulated clearance
    assert g.hard <= 1e-6                                          # x(2) = 1 re-simulated
    st = ViolationAvoidance(delta1=0.0, delta2=0.2, c0=0.2, rtol=1e-5)
    b = confirm_bisection(mm, grid, g.z, g.delta, st)
    assert b.success, b.message
    lo, hi = b.maxmin.bracket                                      # lo attained (Ψ = 0 on the dense grid), hi not
    assert lo == b.cost and hi - lo < 1e-5 * lo + 1e-9
    assert lo <= 0.5 + 1e-6 < hi + 1e-6                            # the analytic root lies in the proven bracket
    assert b.cost == pytest.approx(0.5, rel=2e-5)
    assert len(b.outer) <= 4                                       # a narrow first bracket: few auxiliary solves
    assert b.outer[0].value("psi") == 0.0 and b.outer[0].value("delta") < g.delta


@pytest.mark.parametrize("p", [1, 4])
@pytest.mark.parametrize("formulation", ["multiple-shooting", "single-shooting"])
def test_grid_epigraph_formulations_reach_the_analytic_delta(formulation, p):
    """Lifted boundary states or one sweep from x0 (p = 1: nothing to lift): δ* = 0.5 analytic (tube
    docstring), the re-simulated clearance to 1e-5 relative, x(2) = 1 re-simulated."""
    g = grid_epigraph(tube(), ControlGrid(p=p), 0.0, formulation=formulation)
    assert g.success, g.ipopt
    assert g.delta == pytest.approx(0.5, rel=1e-5)
    assert g.hard <= 1e-6


def test_grid_epigraph_formulation_is_checked():
    with pytest.raises(OptionsError, match="formulation"):
        grid_epigraph(tube(), ControlGrid(p=4), 0.0, formulation="collocation")


def test_plan_method_is_checked():
    with pytest.raises(OptionsError, match="MaxminPlan.method"):
        MaxminPlan(starts=(("zero", 0.0),), method="fast")


@pytest.mark.slow
def test_robot_one_obstacle_epigraph_first_reaches_the_bisection_pipelines_delta():
    """robot-one-obstacle, p = 20: δ no lower than the bisection pipeline's δ from every start,
    0.5568805904 (the "bisection" run of benchmarks/results/maxmin_speed.json, measured 2026-12-22), to 1e-6
    relative."""
    from cpet.examples import get
    from cpet.reproduce import reproduce

    t0 = time.process_time()
    rec, sol = reproduce(get("robot-one-obstacle"))
    assert rec["extra"]["method"] == "epigraph-first"
    assert rec["success"] and rec["max_violation"] <= 1e-6
    assert rec["value"] >= 0.5568805904 * (1 - 1e-6)
    lo, hi = sol.maxmin.bracket
    assert hi - lo < 1e-4 * lo + 1e-9                              # the bisection's rtol: a proven bracket
    assert time.process_time() - t0 < 120                          # CPU seconds; measured 17 s (the old path ~150 s)
