"""cpet's certificate against an independent re-simulation, on controls cpet did not compute.

CasADi's time-scaled collocation (``benchmarks/zoo_reference.py``, warm from its equal-interval
solution) gives a piecewise-constant control with unequal interval durations d_k.  cpet's
verify() re-simulates that control from the zoo's own statement of the problem (``cpet.zoo``:
written separately from ``zoo_reference.SPECS``), with θ_k = P·d_k.  The two re-simulations
(both DOP853, rtol 1e-10) must agree on the cost to 1e-8 relative, on the terminal error and on
the largest path value to 1e-6 (their dense grids differ: 10⁴ points per unit time against
max(200, 10⁴/P) per interval)."""

import pathlib
import sys

import numpy as np
import pytest

from cpet import zoo
from cpet.grid import ControlGrid
from cpet.verify import verify

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "benchmarks"))
import zoo_reference as zr  # noqa: E402


def _casadi_time_scaled(name):
    spec = zr.SPECS[name]
    equal = zr.solve_once(spec, spec.P, 1, zr.first_guess(spec, spec.P))
    warm = zr.solve_once(spec, spec.P, 1, equal["guess"], time_scaled=True)
    assert warm["success"], warm["status"]
    return spec, warm


def _as_z(layout, U, d, params):
    z = np.zeros(layout.n)
    z[layout.slices["sigma"]] = np.asarray(U, dtype=float).reshape(-1)
    z[layout.slices["theta"]] = layout.grid.p * np.asarray(d, dtype=float)
    z[layout.slices["params"]] = params
    return z


@pytest.mark.parametrize("name", ["bryson-denham", "orbit-raising", "brachistochrone", "van-der-pol"])
def test_verify_agrees_with_an_independent_resimulation_of_a_time_scaled_control(name):
    spec, sol = _casadi_time_scaled(name)
    theirs = zr.resimulate(spec, sol["U"], sol["T"], sol["p"], sol["d"])
    problem = zoo.get(name).problem()
    layout = ControlGrid(p=spec.P).layout(problem, 0)
    ver = verify(problem, layout, _as_z(layout, sol["U"], sol["d"], sol["p"]))
    assert ver.ok, ver.message
    assert ver.T == pytest.approx(float(np.sum(sol["d"])), rel=1e-12)
    assert ver.cost == pytest.approx(theirs["resimulated_cost"], rel=1e-8)
    terminal = max((abs(v) for v in ver.terminal_errors.values()), default=0.0)
    assert terminal == pytest.approx(theirs["terminal_error"], abs=1e-6)
    if problem.path:
        ours = max(c.max for c in ver.constraints.values())
        assert ours == pytest.approx(theirs["max_path_value"], abs=1e-6)
