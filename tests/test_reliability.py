"""Interruption, numerical failure and determinism of solve() (issue 10, engine part)."""

import numpy as np
import pytest

import cpet
from cpet import ControlGrid, Status
from cpet.evaluate import Evaluator
from cpet.examples import get
from cpet.examples.crane import crane
from cpet.examples.teo import teo


def test_ctrl_c_between_outer_steps_keeps_the_last_verified_iterate():
    rows = []

    def stop_at_second(row):
        rows.append(row)
        if len(rows) == 2:
            raise KeyboardInterrupt

    sol = cpet.solve(teo(), ControlGrid(p=5, steps=8), strategy="penalty", callback=stop_at_second)
    assert sol.status is Status.INTERRUPTED and len(sol.outer) == 2
    assert np.all(np.isfinite(sol.z))


def test_ctrl_c_inside_the_nlp_returns_the_best_iterate(monkeypatch):
    calls = {"n": 0}
    original = Evaluator.values_and_jacobian

    def interrupt_later(self, z, w=()):
        calls["n"] += 1
        if calls["n"] == 15:
            raise KeyboardInterrupt
        return original(self, z, w)

    monkeypatch.setattr(Evaluator, "values_and_jacobian", interrupt_later)
    sol = cpet.solve(get("lq").problem(), ControlGrid(p=10, time_scaling=False))
    assert sol.status is Status.INTERRUPTED and "interrupted" in sol.message
    assert np.isfinite(sol.cost)


def test_state_reaching_a_singularity_gives_a_numerical_status_with_where():
    # The crane's x6' has 1/x2; starting at x2 = 0.3 drives x2 through 0 (issue 10).
    pb = crane(x0=(0.0, 0.3, 0.0, 0.0, -1.0, 0.0))
    sol = cpet.solve(pb, ControlGrid(p=5, steps=4), strategy=cpet.Penalty(max_outer=3))
    assert sol.status is Status.NUMERICAL and not sol.success
    assert "t = " in sol.message and "x2=" in sol.message


@pytest.mark.parametrize("name, p", [("lq", 10), ("robot-min-time", 4), ("teo-free", 10)])
def test_same_problem_twice_gives_bit_identical_results(name, p):
    """Fast variants (small p) in CI; the fast set at reproduction settings is the slow test below."""
    ex = get(name)
    grid = ControlGrid(p=p, family=ex.grid.family, time_scaling=ex.grid.time_scaling)
    a = cpet.solve(ex.problem(), grid, ex.strategy, guess=ex.guess)
    b = cpet.solve(ex.problem(), grid, ex.strategy, guess=ex.guess)
    assert a.z.tobytes() == b.z.tobytes() and a.cost == b.cost


@pytest.mark.slow
@pytest.mark.parametrize("name", __import__("cpet.examples", fromlist=["fast_set"]).fast_set())
def test_every_fast_set_example_is_bit_identical_at_reproduction_settings(name):
    a_rec, a = get(name).reproduce()
    b_rec, b = get(name).reproduce()
    assert a.z.tobytes() == b.z.tobytes() and a.cost == b.cost and a_rec["value"] == b_rec["value"]
