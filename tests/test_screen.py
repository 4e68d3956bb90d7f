"""The screened inner check (cpet.screen): the dense grid's maxima on a sparse grid, and the full
certificate wherever the screen does not reject."""

import importlib
import json

import numpy as np
import pytest

from cpet import ControlGrid, PathConstraint, Problem, solve
from cpet.examples import get
from cpet.screen import STRIDE, ScreenedJudge, screen
from cpet.strategies.exact_penalty import ExactPenalty
from cpet.verify import certify, resimulate, verify

csolve = importlib.import_module("cpet.solve")   # the module: ``cpet.solve`` the name is the function
P, POINTS = 10, 2000           # 201 dense points per interval, 5e-4 apart; the screen sees every 10th
SPIKE_T = 0.2 + 3 * 0.1 / 200  # a dense point of interval 2 that the screen does not sample
SPIKE_W = 5e-5                 # e^-100 at the neighbouring dense points, e^-25 at the nearest RK4 stage (t = 0.20125)


def record(ver) -> str:
    return json.dumps(ver.to_dict(), sort_keys=True)


def _spiked(excess: float = 1e-3) -> Problem:
    """teo-free (Example 5.1 without its constraint) with g(t) = t/2 − 1 + a·exp(−((t − t_s)/w)²) ≤ 0,
    a = 1 − t_s/2 + excess: violated by ``excess`` (by hand: g(t_s) = excess) only within a window much narrower
    than the screen's spacing, at a dense point; elsewhere g ≤ −1/2, its largest value at t = 1."""
    teo = get("teo").problem(constrained=False)
    a = 1.0 - SPIKE_T / 2 + excess
    spike = PathConstraint("spike", lambda t, x, u, p: t / 2 - 1.0 + a * np.exp(-((t - SPIKE_T) / SPIKE_W) ** 2))
    return Problem(states=teo.states, controls=teo.controls, dynamics=teo.dynamics, x0=teo.x0, T=1.0,
                   control_bounds=(-20.0, 20.0), running_cost=teo.running_cost, path=[spike], name="teo-spiked")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_screen_finds_the_dense_grid_maxima_of_verify(seed):
    """On random controls of Example 5.1 (teo) the screen's record equals verify()'s in every number but the
    between-sample bound, which the screen does not form (NaN, order 0)."""
    pb = get("teo").problem()
    layout = ControlGrid(p=20).layout(pb)
    lo, hi = layout.bounds()
    rng = np.random.default_rng(seed)
    z = np.where(np.isfinite(hi), lo + (np.minimum(hi, 1e3) - lo) * rng.random(layout.n), 0.0)
    resim = resimulate(pb, layout, z)
    full, cheap = certify(resim), screen(resim)
    assert record(full) == record(verify(pb, layout, z))
    assert full.max_violation > 1e-3                       # the random control violates g: the case the screen is for
    a, b = full.to_dict(), cheap.to_dict()
    for d in (a, b):
        d.pop("settings")
        for c in d["constraints"].values():
            c.pop("bound"), c.pop("order")
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    assert all(np.isnan(c.bound) and c.order == 0 for c in cheap.constraints.values())
    assert "screened" in cheap.settings.method


def test_a_violation_between_the_screened_points_is_missed_by_the_screen_only():
    """The spike: the screen (every 10th dense point) finds g(1) = −1/2, verify() finds g(t_s) = 1e-3 (by hand)."""
    pb = _spiked()
    layout = ControlGrid(p=P, time_scaling=False).layout(pb)
    z = np.zeros(layout.n)
    resim = resimulate(pb, layout, z, points_per_unit=POINTS)
    assert screen(resim).constraints["spike"].max == pytest.approx(-0.5, abs=1e-12)
    full = certify(resim)
    assert full.constraints["spike"].max == pytest.approx(1e-3, rel=1e-9)
    assert full.constraints["spike"].t == pytest.approx(SPIKE_T, abs=1e-15)
    judge = ScreenedJudge(pb, layout, points_per_unit=POINTS)
    assert record(judge(z)) == record(full) == record(verify(pb, layout, z, points_per_unit=POINTS))
    assert STRIDE > 3      # t_s is the 3rd dense point of its interval: not screened


def test_a_step_the_screen_rejects_gets_the_screened_record():
    """Example 5.1 under u = 20: x2 climbs towards 20, g = x2 − 8(t − 0.5)² + 0.5 far above tol.  The screened
    points are verify()'s own dense points on the same re-simulation, so the screen's maximum is verify()'s."""
    pb = get("teo").problem()
    layout = ControlGrid(p=P, time_scaling=False).layout(pb)
    z = np.full(layout.n, 20.0)
    judge = ScreenedJudge(pb, layout, points_per_unit=POINTS, tol=1e-6)
    cheap, full = judge(z), verify(pb, layout, z, points_per_unit=POINTS)
    assert "screened" in cheap.settings.method and cheap.max_violation > 1.0
    assert cheap.max_violation == full.max_violation and cheap.cost == full.cost
    assert record(judge.certify(z)) == record(full)


def _solve(pb, inner_check, strategy, monkeypatch=None, seen=None):
    if seen is not None:
        make = csolve._judge

        def spying(*a):
            judge = make(*a)

            def call(z):
                out = judge(z)
                seen.append((screen(judge._resimulation(z)).max_violation, out.max_violation))
                return out
            call.certify = judge.certify
            return call
        monkeypatch.setattr(csolve, "_judge", spying)
    return solve(pb, ControlGrid(p=P, time_scaling=False), strategy, starts="single", verify_points=POINTS,
                 inner_check=inner_check)


def steps(sol) -> str:
    return repr([(s.step, s.cost, s.violation, s.nit, s.action, dict(s.values)) for s in sol.outer])


def test_a_step_the_screen_accepts_and_verify_rejects_does_not_end_the_loop(monkeypatch):
    """The spike cannot be removed by any control: every step is violated by 1e-3.  The screen accepts the first
    step (it misses the spike); the full certificate rejects it, and the loop goes on to the budget and ends
    infeasible — the same steps as with verify() in full at every step."""
    pb, strategy = _spiked(), ExactPenalty(max_outer=2)
    seen = []
    screened = _solve(pb, "screened", strategy, monkeypatch, seen)
    monkeypatch.undo()
    full = _solve(pb, "full", strategy)
    assert seen[0][0] <= 1e-6 < seen[0][1]                  # the screen accepted, the full certificate did not
    assert len(screened.outer) == 2 and screened.status.name == "INFEASIBLE"
    assert steps(screened) == steps(full)
    assert record(screened.verification) == record(full.verification)
    layout = ControlGrid(p=P, time_scaling=False).layout(pb, 1)
    assert record(screened.verification) == record(verify(pb, layout, screened.z, points_per_unit=POINTS))


def test_inner_check_full_and_screened_take_the_same_steps_on_example_5_1():
    """teo (Example 5.1), p = 10, exact penalty: the same outer steps, cost and Verification either way; the
    returned Verification is verify()'s of the returned control, bound and all."""
    pb = get("teo").problem()
    full = _solve(pb, "full", "exact-penalty")
    screened = _solve(pb, "screened", "exact-penalty")
    assert full.success and screened.success
    assert steps(full) == steps(screened) and full.cost == screened.cost
    layout = ControlGrid(p=P, time_scaling=False).layout(pb, 1)
    fresh = verify(pb, layout, screened.z, points_per_unit=POINTS)
    assert record(screened.verification) == record(full.verification) == record(fresh)
    assert screened.verification.certificate == fresh.certificate == "proven"
