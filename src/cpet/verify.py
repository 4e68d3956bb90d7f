"""verify(): the independent judge of a parameterized control.

Re-simulates the control with scipy's adaptive DOP853 (rtol 1e-10) on the
user's own functions evaluated on floats — not on the traced graph the solver
differentiated — interval by interval, so no step straddles a switching
time (``cpet.simulate``).  Each continuous constraint is checked on a dense grid
(default 10⁴ points per unit of scaled time s, i.e. 10⁴/p per interval, both ends
of every interval included), which is the dense-grid feasibility check of
Remark 5.7.  The cost, the terminal errors and the canonical constraints are
recomputed.  The result is a :class:`cpet.verification.Verification`.  ``verify`` is
``certify(resimulate(...))``: the re-simulation and the dense check, apart so that the screened
inner check of the outer loops (``cpet.screen``) can check the same re-simulation more sparsely
first.  ``path_samples`` gives
the same re-simulation's dense samples themselves (the attainability tests of the bisection
integrate over them).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from .errors import ProblemError
from .grid import Layout
from .nlp.slsqp import single_blas_thread
from .simulate import SimulationBudget, SimulationFailed, integrate_pieces
from .verification import CanonicalCheck, ConstraintCheck, Verification, VerifySettings, WaypointCheck
from .waypoints import waypoint_rows

__all__ = ["verify", "resimulate", "certify", "Resimulation", "path_values", "path_samples", "IntervalSamples",
           "BUDGET_SECONDS"]

BUDGET_SECONDS = 20.0


def _call(fn, *args) -> np.ndarray:
    with np.errstate(all="ignore"):          # NaN/inf are judged by verify(), not warned about
        return np.asarray(fn(*args), dtype=float).reshape(-1)


SPOT_CHECKS = 5


def _pointwise(fn, t, x, u, params) -> float:
    return float(np.asarray(fn(t, x, u, params), dtype=float).reshape(-1)[0])


def path_values(fn, ts, X, U, params) -> np.ndarray:
    """g at every dense point, as the user's function gives it point by point.

    A vectorized call (t, X, U of all points at once) is tried first for speed and accepted
    only when it returns one value per point that agrees with pointwise calls at
    ``SPOT_CHECKS`` points spread over the grid; otherwise (a reduction over the state
    vector such as ``np.sum(x**2)`` or ``np.linalg.norm(x)``, which is exact on symbols but
    collapses the points on arrays) g is evaluated point by point.  NaN is kept: it counts
    as a violation.
    """
    ts = np.asarray(ts, dtype=float)
    try:
        with np.errstate(all="ignore"):
            v = np.asarray(fn(ts, X, U, params), dtype=float).reshape(-1)
    except Exception:  # noqa: BLE001 - not vectorizable: point by point below
        v = None
    if v is not None and v.size == ts.size:
        probe = np.unique(np.linspace(0, ts.size - 1, min(SPOT_CHECKS, ts.size)).astype(int))
        with np.errstate(all="ignore"):
            spot = np.array([_pointwise(fn, ts[i], X[:, i], U[:, i], params) for i in probe])
        if np.allclose(v[probe], spot, rtol=1e-12, atol=1e-12, equal_nan=True):
            return v
    with np.errstate(all="ignore"):
        return np.array([_pointwise(fn, t, X[:, i], U[:, i], params) for i, t in enumerate(ts)])


def _decision_vector(layout: Layout, z) -> np.ndarray:
    try:
        z = np.asarray(z, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ProblemError(f"z: not numeric ({exc}); give the decision vector of {layout.n} numbers "
                           "(Solution.z, or a vector laid out by the same ControlGrid).") from exc
    if z.ndim != 1 or z.size != layout.n:
        got = f"shape {z.shape}" if z.ndim != 1 else f"length {z.size}"
        raise ProblemError(f"z: has {got}, expected length {layout.n} (the layout of this problem and grid: "
                           f"{', '.join(f'{k} {v.stop - v.start}' for k, v in layout.slices.items() if v.stop > v.start)}); "
                           "give Solution.z, or the problem and grid it was solved with.")
    return z


def _floats(fn, *args) -> np.ndarray:
    """fn(*args) as a flat float array; NaN/inf are not warned about when the caller runs under
    ``np.errstate(all="ignore")`` (the re-simulation does, once for all its evaluations)."""
    return np.asarray(fn(*args), dtype=float).reshape(-1)


def _augmented_rhs(pb, params, family, sig):
    """rhs_for(k, t0, t1): dy/dt = (f, L0, L_i) on interval k with the family's u(t) (to be integrated
    under ``np.errstate(all="ignore")``: NaN/inf are judged by verify(), not warned about)."""
    running = [pb.running_cost] + [c.running for c in pb.canonical]
    integrands = [(i, fn) for i, fn in enumerate(running) if fn is not None]
    n, nq = pb.n, len(running)

    def rhs_for(k, t0, t1):
        u_of = family.on_interval(sig, k, t0, t1)
        inset = 1e-9 * (t1 - t0)
        lo, hi = t0 + inset, t1 - inset

        def rhs(t, yy):
            t = min(max(t, lo), hi)  # one-sided limits at the interval's ends (jumps in t at switches)
            x, u = yy[:n], u_of(t)
            dq = np.zeros(nq)
            for i, fn in integrands:
                dq[i] = _floats(fn, t, x, u, params)[0]
            return np.concatenate([_floats(pb.dynamics, t, x, u, params), dq])

        return rhs

    return rhs_for, nq


@dataclass(frozen=True)
class Resimulation:
    """verify()'s re-simulation of one control: the pieces (``cpet.simulate``) and what the sampled
    check reads, or ``failed``, the record of a re-simulation that stopped early."""

    problem: object
    layout: Layout
    tau: np.ndarray
    sig: np.ndarray
    params: np.ndarray
    y0: np.ndarray
    settings: VerifySettings
    pieces: tuple = ()
    failed: Verification | None = None

    @property
    def per_interval(self) -> int:
        """Dense-grid points per control interval, both ends included (10⁴/p by default)."""
        return max(2, math.ceil(self.settings.points_per_unit / self.layout.grid.p) + 1)


def verify(problem, layout: Layout, z, *, points_per_unit: int = 10_000, rtol: float = 1e-10,
           atol: float = 1e-12, tol: float = 1e-6, budget: float = BUDGET_SECONDS) -> Verification:
    """Re-simulate control z and check every constraint; return the Verification record.

    ``tol`` is the tolerance the certificate is stated against (``Verification.certificate``);
    ``budget`` bounds the wall-clock seconds: past it the record is a failed one saying so.
    DOP853 gives way to Radau on an interval where it needs too many steps (``simulate``).
    """
    with single_blas_thread():   # DOP853's steps and the dense check call BLAS: one thread, whatever runs alongside
        return certify(resimulate(problem, layout, z, points_per_unit=points_per_unit, rtol=rtol, atol=atol,
                                  tol=tol, budget=budget))


def resimulate(problem, layout: Layout, z, *, points_per_unit: int = 10_000, rtol: float = 1e-10,
               atol: float = 1e-12, tol: float = 1e-6, budget: float = BUDGET_SECONDS) -> Resimulation:
    """The re-simulation of verify() (its arguments), without the sampled check (``certify``)."""
    z = _decision_vector(layout, z)
    deadline = time.monotonic() + float(budget)
    tau, sig = layout.switching_times(z), layout.sigma_matrix(z)
    params = z[layout.slices["params"]]
    pb, p = problem, layout.grid.p
    rhs_for, nq = _augmented_rhs(pb, params, layout.family, sig)
    y0 = np.concatenate([pb.x0, np.zeros(nq)])
    intervals = [(k, float(tau[k]), float(tau[k + 1])) for k in range(p)]
    settings = VerifySettings("DOP853", float(rtol), float(atol), int(points_per_unit), float(tol), float(budget))
    out = Resimulation(pb, layout, tau, sig, params, y0, settings)
    try:
        with np.errstate(all="ignore"), single_blas_thread():
            pieces = integrate_pieces(intervals, rhs_for, y0, rtol=settings.rtol, atol=settings.atol, deadline=deadline)
    except SimulationFailed as exc:
        where = ", ".join(f"{name}={v:.4g}" for name, v in zip(pb.states, exc.y[:pb.n]))
        message = (f"re-simulation failed on the interval starting at t = {exc.t0:.6g}: {exc} "
                   f"(stopped at t = {exc.t_stop:.6g} with {where})")
        return replace(out, failed=Verification.failed(message, exc.nfev, settings))
    except SimulationBudget as exc:
        return replace(out, failed=Verification.failed(f"verify() budget of {settings.budget:g} s ran out ({exc}); "
                                                       "raise verify's budget or check the dynamics for stiffness",
                                                       0, settings))
    radau = sum(pc.method != "DOP853" for pc in pieces)
    if radau:
        settings = replace(settings, method=f"DOP853 (Radau on {radau} stiff interval{'s' * (radau > 1)})")
    return replace(out, pieces=tuple(pieces), settings=settings)


def certify(resim: Resimulation) -> Verification:
    """verify()'s record of a re-simulation: every constraint on the dense grid with its between-sample
    bound (Lemma 3.1, ``cpet.bounds``), the cost, the terminal errors, the canonical constraints."""
    if resim.failed is not None:
        return resim.failed
    pb, layout = resim.problem, resim.layout
    worst = _sample_path(pb, layout.family, resim.sig, resim.params, resim.pieces, resim.per_interval)
    return checked(resim, worst)


def checked(resim: Resimulation, worst: dict) -> Verification:
    """The record of a finished re-simulation given its path constraints' checks ``worst``."""
    pieces, pb = resim.pieces, resim.problem
    y = pieces[-1].y_end if pieces else resim.y0
    ver = _report(pb, y, resim.tau, resim.params, worst, sum(pc.nfev for pc in pieces), resim.settings)
    return _with_waypoints(ver, pb, resim.layout, pieces, resim.y0, resim.tau, resim.params)


def _with_waypoints(ver: Verification, pb, layout: Layout, pieces, y0, tau, params) -> Verification:
    """The record with every waypoint row checked on the re-simulated state at its switching time."""
    if not pb.waypoints:
        return ver
    checks = {}
    for j, name, kind, state in waypoint_rows(pb, layout.grid.time_scaling):
        wp, k = pb.waypoints[j], layout.waypoint_k[j]
        x = _state_at_boundary(pieces, k, y0)[:pb.n]
        if kind == "time":
            value = float(tau[k]) - wp.t
        elif kind == "state":
            value = float(x[pb.states.index(state)]) - wp.states[state]
        else:
            value = float(_call(wp.fun, wp.t, x, params)[0])
        checks[name] = WaypointCheck(value, float(tau[k]))
    worst = max((c.violation for c in checks.values()), default=0.0)
    return replace(ver, waypoints=checks, max_violation=max(ver.max_violation, worst))


def _state_at_boundary(pieces, k: int, y0) -> np.ndarray:
    """y(τ_k): the end of the last re-simulated interval before τ_k (y0 when there is none)."""
    before = [pc for pc in pieces if pc.k < k]
    return before[-1].y_end if before else np.asarray(y0, dtype=float)


@dataclass(frozen=True)
class IntervalSamples:
    """The dense samples of one re-simulated interval k = [t0, t1]: t, x, u and every path constraint's
    g, |dg/dt| and |d²g/dt²| (``cpet.bounds``), rows in the order of ``problem.path``."""

    k: int
    t: np.ndarray
    x: np.ndarray
    g: np.ndarray
    gdot: np.ndarray
    gddot: np.ndarray


def _interval_samples(pb, family, sig, params, pieces, per_interval: int):
    """IntervalSamples of every re-simulated interval, ``per_interval`` points each (both ends included)."""
    from .bounds import PathDerivatives

    deriv = PathDerivatives.of(pb)
    for pc in pieces:
        ts = np.linspace(pc.t0, pc.t1, per_interval)
        X = pc.sol(ts)[:pb.n]
        u_of = family.on_interval(sig, pc.k, pc.t0, pc.t1)
        U = np.stack([u_of(t) for t in ts], axis=1)
        udot = (np.asarray(u_of(pc.t1), dtype=float) - np.asarray(u_of(pc.t0), dtype=float)) / (pc.t1 - pc.t0)
        gdot, gddot = deriv.at(ts, X, U, np.repeat(udot[:, None], ts.size, axis=1), params)
        G = np.stack([path_values(g.fun, ts, X, U, params) for g in pb.path]) if pb.path else np.zeros((0, ts.size))
        yield IntervalSamples(pc.k, ts, X, G, gdot, gddot)


def _sample_path(pb, family, sig, params, pieces, per_interval: int) -> dict:
    """The largest g_i on the dense grid of every interval, where it occurs, and the largest
    between-sample bound (``cpet.bounds``)."""
    from .bounds import between_samples

    worst = {g.name: ConstraintCheck(-math.inf, math.nan) for g in pb.path}
    bound = {g.name: (-math.inf, 0) for g in pb.path}
    if not pb.path:
        return worst
    for smp in _interval_samples(pb, family, sig, params, pieces, per_interval):
        for i, g in enumerate(pb.path):
            b = between_samples(smp.g[i], smp.gdot[i], smp.gddot[i], float(smp.t[1] - smp.t[0]))
            if not b[0] <= bound[g.name][0]:
                bound[g.name] = b
            worst[g.name] = _worse(worst[g.name], smp.g[i], smp.t, smp.k)
    return {name: replace(c, bound=float(bound[name][0]), order=int(bound[name][1])) for name, c in worst.items()}


def path_samples(problem, layout: Layout, z, *, points_per_unit: int = 10_000, rtol: float = 1e-10,
                 atol: float = 1e-12, budget: float = BUDGET_SECONDS) -> list[IntervalSamples]:
    """The dense samples of verify() itself: the same re-simulation (DOP853, interval by interval) and the
    same grid (``points_per_unit`` per unit of scaled time), every path constraint on it.

    Raises SimulationFailed or SimulationBudget when the re-simulation stops early (verify() reports that
    as a failed Verification instead).
    """
    z = _decision_vector(layout, z)
    tau, sig = layout.switching_times(z), layout.sigma_matrix(z)
    params, p = z[layout.slices["params"]], layout.grid.p
    rhs_for, nq = _augmented_rhs(problem, params, layout.family, sig)
    y0 = np.concatenate([problem.x0, np.zeros(nq)])
    with np.errstate(all="ignore"):
        pieces = integrate_pieces([(k, float(tau[k]), float(tau[k + 1])) for k in range(p)], rhs_for, y0, rtol=rtol,
                                  atol=atol, deadline=time.monotonic() + float(budget))
    per_interval = max(2, math.ceil(points_per_unit / p) + 1)
    return list(_interval_samples(problem, layout.family, sig, params, pieces, per_interval))


def _worse(current: ConstraintCheck, vals: np.ndarray, ts: np.ndarray, k: int) -> ConstraintCheck:
    """``current`` or this interval's largest value, whichever is worse (a NaN found first stays)."""
    if np.isnan(current.max):
        return current
    bad = np.flatnonzero(np.isnan(vals))
    i = int(bad[0]) if bad.size else int(np.argmax(vals))
    if np.isnan(vals[i]) or vals[i] > current.max:
        return ConstraintCheck(float(vals[i]), float(ts[i]), k)
    return current


def _report(pb, y, tau, params, worst, nfev, settings) -> Verification:
    n = pb.n
    xT, T, q = y[:n], float(tau[-1]), y[n:]
    cost = q[0] + (_call(pb.terminal_cost, T, xT, params)[0] if pb.terminal_cost else 0.0)
    terminal = {name: float(xT[pb.states.index(name)] - v) for name, v in pb.terminal.items()}
    T_lo, T_hi = pb.T_bounds
    horizon = max(T_lo - T, T - T_hi, 0.0)
    canonical = {}
    for i, c in enumerate(pb.canonical):
        val = q[i + 1] + (_call(c.terminal, T, xT, params)[0] if c.terminal else 0.0)
        canonical[c.name] = CanonicalCheck(float(val), c.kind)
    viol = [w.violation for w in worst.values()]
    viol += [math.inf if math.isnan(e) else abs(e) for e in terminal.values()] + [horizon]
    viol += [c.violation for c in canonical.values()]
    return Verification(ok=True, cost=float(cost), T=T, x_final=xT, terminal_errors=terminal,
                        horizon_violation=float(horizon), constraints=worst, canonical=canonical,
                        max_violation=float(max(viol, default=0.0)), nfev=int(nfev), settings=settings)
