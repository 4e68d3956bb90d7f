"""verify(): the independent judge — its record, its inputs, and that it cannot be fooled."""

import numpy as np
import pytest

from cpet import ControlGrid, PathConstraint, Problem, ProblemError
from cpet.verify import verify


def make(**kw):
    base = dict(states=["x1", "x2"], controls=["u"], dynamics=lambda t, x, u, p: [x[1], -x[1] + u[0]],
                x0=[0.0, -1.0], T=1.0, control_bounds=(-20, 20), running_cost=lambda t, x, u, p: x[0] ** 2 + u[0] ** 2)
    base.update(kw)
    return Problem(**base)


# -- verify() on a decision vector of the wrong size ------------------------------------------------------------------
@pytest.mark.parametrize("z, match", [
    (np.zeros(3), r"z: has length 3, expected length 8 \(the layout of this problem and grid: sigma 4, theta 4\); give Solution\.z"),
    (np.zeros(9), r"z: has length 9, expected length 8"),
    (np.zeros((2, 4)), r"z: has shape \(2, 4\), expected length 8"),
    (["a"] * 8, r"z: not numeric .*give the decision vector of 8 numbers"),
], ids=["short", "long", "2d", "strings"])
def test_verify_wrong_z(z, match):
    from cpet.verify import verify

    pb = make()
    with pytest.raises(ProblemError, match=match):
        verify(pb, ControlGrid(p=4).layout(pb), z)
    assert verify(pb, ControlGrid(p=4).layout(pb), np.full(8, 1.0)).ok   # the right length still works


# -- verify() cannot be fooled --------------------------------------------------------------------------
def _mover(path):
    """A 2-D mover going straight from (-1, 0) to (1, 0) in T = 1 under u = (2, 0)."""
    return Problem(states=["x", "y"], controls=["ux", "uy"], dynamics=lambda t, x, u, p: [u[0], u[1]], x0=[-1.0, 0.0],
                   T=1.0, running_cost=lambda t, x, u, p: u[0] ** 2 + u[1] ** 2, path=path)


@pytest.mark.parametrize("form", ["sum", "norm", "mean", "vectorized"])
def test_a_constraint_written_with_a_reduction_is_checked_point_by_point(form):
    """The straight path crosses the disc x² + y² ≤ 0.25 through its centre: max g = 0.25 at t = 0.5 (by hand).
    A reduction over the state vector collapses all dense points into one number when called on arrays."""
    g = {"sum": lambda t, x, u, p: 0.25 - np.sum(x[:2] ** 2),
         "norm": lambda t, x, u, p: 0.5 - np.linalg.norm(x[:2]),
         "mean": lambda t, x, u, p: 0.125 - np.mean(x[:2] ** 2),
         "vectorized": lambda t, x, u, p: 0.25 - x[0] ** 2 - x[1] ** 2}[form]
    pb = _mover([PathConstraint("disc", g)])
    layout = ControlGrid(p=1, time_scaling=False).layout(pb)
    ver = verify(pb, layout, np.array([2.0, 0.0]))
    expected = {"sum": 0.25, "norm": 0.5, "mean": 0.125, "vectorized": 0.25}[form]
    assert ver.constraints["disc"].max == pytest.approx(expected, abs=1e-9)
    assert ver.constraints["disc"].t == pytest.approx(0.5, abs=1e-4)
    assert ver.certificate == "violated" and ver.max_violation == pytest.approx(expected, abs=1e-9)


def test_nan_in_a_path_constraint_is_a_violation():
    """log(1 − x) leaves its domain once x ≥ 1 (x = −1 + 2t: for t ≥ 1): at t = 1 it is −inf... and beyond, NaN.
    Moving to x = 1.5 makes the second half NaN: verify must report it, never 'feasible'."""
    pb = Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [u[0]], x0=[0.0], T=1.0,
                 path=[PathConstraint("barrier", lambda t, x, u, p: -np.log(1.0 - x[0]) - 10.0)])
    layout = ControlGrid(p=1, time_scaling=False).layout(pb)
    ver = verify(pb, layout, np.array([1.5]))
    assert np.isnan(ver.constraints["barrier"].max) and ver.max_violation == np.inf
    assert ver.certificate == "violated" and not ver.feasible(1e-6)


def test_nan_in_a_canonical_constraint_is_a_violation():
    from cpet import Canonical

    pb = Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [u[0]], x0=[0.0], T=1.0,
                 canonical=[Canonical("c", terminal=lambda T, x, p: np.sqrt(0.5 - x[0]) - 1.0)])
    layout = ControlGrid(p=1, time_scaling=False).layout(pb)
    assert verify(pb, layout, np.array([0.2])).max_violation == 0.0                  # √0.3 − 1 < 0: met
    ver = verify(pb, layout, np.array([1.0]))                                          # √(−0.5): NaN
    assert ver.max_violation == np.inf and ver.canonical["c"].violation == np.inf


def test_a_violation_narrower_than_the_samples_is_not_certified():
    """g = −0.001 + 0.009 exp(−((t − t0)/w)²) with w a third of the sample spacing, centred between two
    samples: the samples see g ≤ −5.4e-5 (feasible), the peak is +0.008.  The certificate must not say
    proven: the first-order bound with the sampled |ġ| ≈ 85 gives ~4e-3 > tol."""
    per, p = 101, 1                                        # points_per_unit 100: spacing 0.01
    spacing = 1.0 / (per - 1)
    t0, w = 0.5 + spacing / 2, spacing / 3
    pb = Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p_: [u[0]], x0=[0.0], T=1.0,
                 path=[PathConstraint("spike", lambda t, x, u, p_: -0.001 + 0.009 * np.exp(-((t - t0) / w) ** 2))])
    ver = verify(pb, ControlGrid(p=p, time_scaling=False).layout(pb), np.array([0.0]), points_per_unit=100)
    c = ver.constraints["spike"]
    assert c.max < 0 and ver.max_violation == 0.0                   # the samples miss the spike
    assert c.bound > 1e-6 and ver.certificate == "sampled"           # ... and the certificate says so
    assert "feasible on the samples only" in ver.statement


def test_a_smooth_active_constraint_is_proven():
    """x = −1 + 2t against x ≤ 1.5 (g = x − 1.5, max −0.5 at t = 1): both bounds are far below tol."""
    pb = _mover([PathConstraint("cap", lambda t, x, u, p: x[0] - 1.5)])
    ver = verify(pb, ControlGrid(p=2, time_scaling=False).layout(pb), np.array([2.0, 0.0, 2.0, 0.0]))
    assert ver.certificate == "proven" and ver.constraints["cap"].bound == pytest.approx(-0.5, abs=1e-3)


def test_stiff_dynamics_switch_to_radau_within_seconds():
    """x' = −10⁶ (x − u), x(0) = 0, u = 1: x(1) = 1 − e^(−10⁶) = 1 (to round-off)."""
    import time

    pb = Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [-1e6 * (x[0] - u[0])], x0=[0.0], T=1.0,
                 running_cost=lambda t, x, u, p: u[0] ** 2)
    start = time.monotonic()
    ver = verify(pb, ControlGrid(p=1, time_scaling=False).layout(pb), np.array([1.0]))
    assert time.monotonic() - start < 30
    assert ver.ok and "Radau" in ver.settings.method and ver.x_final[0] == pytest.approx(1.0, abs=1e-8)


def test_after_one_stiff_interval_the_later_ones_start_with_radau():
    """x' = −10⁶ (x − u) on 8 intervals, u = 1: DOP853 gives way to Radau on the first interval only
    (each DOP853 attempt costs its whole evaluation cap); x(1) = 1 − e^(−10⁶) = 1 to round-off."""
    from cpet.simulate import STIFF_NFEV, integrate_pieces

    calls = [0]

    def rhs(t, y):
        calls[0] += 1
        return -1e6 * (y - 1.0)

    pieces = integrate_pieces([(k, k / 8, (k + 1) / 8) for k in range(8)], lambda k, t0, t1: rhs, [0.0])
    assert [p.method for p in pieces] == ["Radau"] * 8
    assert pieces[-1].y_end[0] == pytest.approx(1.0, abs=1e-8)
    assert calls[0] < 2 * STIFF_NFEV            # DOP853's evaluation cap is paid once, not on every interval


@pytest.mark.parametrize("inner_check", ["full", "screened"])
def test_a_solve_on_stiff_dynamics_verifies_its_answer_once(inner_check, monkeypatch):
    """The final verify() of an iterate the strategy has just judged is not run again: one
    re-simulation per start (measured: 8 Radau intervals, the re-simulation run once)."""
    import importlib

    solve_module = importlib.import_module("cpet.solve")   # the module (cpet.solve is also the function)
    calls = []
    for name in ("cpet.verify", "cpet.screen"):
        module = importlib.import_module(name)
        original = module.resimulate

        def counted(*a, _original=original, **kw):
            calls.append(1)
            return _original(*a, **kw)

        monkeypatch.setattr(module, "resimulate", counted)
    pb = Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [-1e6 * (x[0] - u[0])], x0=[1.0],
                 T=1.0, running_cost=lambda t, x, u, p: x[0] ** 2 + u[0] ** 2, control_bounds=([-1.0], [1.0]))
    sol = solve_module.solve(pb, ControlGrid(p=8, time_scaling=False), starts="single", inner_check=inner_check)
    assert len(calls) == 1
    assert sol.status.name == "NUMERICAL" and "ControlGrid(steps=" in sol.message
    assert "Radau on 8 stiff intervals" in sol.verification.statement


def test_discontinuous_dynamics_end_with_a_clear_status_within_the_budget():
    """x' = −sign(x) from x(0) = 0.5 reaches 0 at t = 0.5 and then chatters: no integrator finishes it
    at rtol 1e-10.  verify() must stop within its budget and say why."""
    import time

    pb = Problem(states=["x"], controls=["u"], dynamics=lambda t, x, u, p: [-np.sign(x[0]) + 0.0 * u[0]], x0=[0.5],
                 T=1.0)
    start = time.monotonic()
    ver = verify(pb, ControlGrid(p=1, time_scaling=False).layout(pb), np.array([0.0]), budget=10.0)
    assert time.monotonic() - start < 30
    if not ver.ok:
        assert "stiff or discontinuous" in ver.message or "budget" in ver.message
    else:                                          # an integrator that steps across cleanly is right too
        assert abs(ver.x_final[0]) <= 1e-6
