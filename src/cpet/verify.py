"""verify(): the independent judge of a parameterized control.

Re-simulates the control with scipy's adaptive DOP853 (rtol 1e-10) on the
user's own functions evaluated on floats — not on the traced graph the solver
differentiated — interval by interval, so no step straddles a switching
time.  Each continuous constraint is checked on a dense grid (default 10⁴
points per unit of scaled time s, i.e. 10⁴/p per interval, both ends of every
interval included), which is the dense-grid feasibility check of Remark 5.7.
The cost, the terminal errors and the canonical constraints are recomputed.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from .errors import ProblemError
from .grid import Layout

__all__ = ["verify"]


def _call(fn, *args) -> np.ndarray:
    return np.asarray(fn(*args), dtype=float).reshape(-1)


def _path_values(fn, ts, X, U, params) -> np.ndarray:
    """g at every dense point; vectorized call first, pointwise if that fails."""
    try:
        v = np.asarray(fn(ts, X, U, params), dtype=float)
        if v.size == 1:
            return np.full(ts.size, float(v))
        if v.size == ts.size:
            return v.reshape(-1)
    except Exception:  # noqa: BLE001 - a function that is not vectorizable; fall back
        pass
    return np.array([float(np.asarray(fn(t, X[:, i], U[:, i], params), dtype=float).reshape(-1)[0]) for i, t in enumerate(ts)])


def verify(problem, layout: Layout, z, *, points_per_unit: int = 10_000, rtol: float = 1e-10, atol: float = 1e-12) -> dict:
    """Re-simulate control z and check every constraint.

    Returns a dict with ``cost``, ``terminal_errors`` {name: x_j(T) − target},
    ``constraints`` {name: {"max": max g, "t": where}}, ``canonical``,
    ``max_violation`` (the largest violation of anything) and the settings.
    """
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
    tau = layout.switching_times(z)
    sig = layout.sigma_matrix(z)
    params = z[layout.slices["params"]]
    pb, p = problem, layout.grid.p
    running = [pb.running_cost] + [c.running for c in pb.canonical]
    integrands = [(i, fn) for i, fn in enumerate(running) if fn is not None]
    n, nq = pb.n, len(running)
    per_interval = max(2, math.ceil(points_per_unit / p) + 1)
    worst = {g.name: {"max": -math.inf, "t": math.nan} for g in pb.path}
    y = np.concatenate([pb.x0, np.zeros(nq)])
    nfev = 0
    for k in range(p):
        t0, t1 = float(tau[k]), float(tau[k + 1])
        if t1 <= t0:
            continue
        u_of = _control(layout, sig, k, t0, t1)

        inset = 1e-9 * (t1 - t0)

        def rhs(t, yy, u_of=u_of, lo=t0 + inset, hi=t1 - inset):
            t = min(max(t, lo), hi)  # one-sided limits at the interval's ends (jumps in t at switches)
            x, u = yy[:n], u_of(t)
            dq = np.zeros(nq)
            for i, fn in integrands:
                dq[i] = _call(fn, t, x, u, params)[0]
            return np.concatenate([_call(pb.dynamics, t, x, u, params), dq])

        sol = solve_ivp(rhs, (t0, t1), y, method="DOP853", rtol=rtol, atol=atol, dense_output=True)
        nfev += sol.nfev
        if not sol.success:
            where = ", ".join(f"{name}={v:.4g}" for name, v in zip(pb.states, sol.y[:n, -1]))
            return _failed(f"{sol.message} (stopped at t = {sol.t[-1]:.6g} with {where})", t0, nfev)
        y = sol.y[:, -1]
        if pb.path:
            ts = np.linspace(t0, t1, per_interval)
            X = sol.sol(ts)[:n]
            U = np.stack([u_of(t) for t in ts], axis=1)
            for g in pb.path:
                vals = _path_values(g.fun, ts, X, U, params)
                i = int(np.argmax(vals))
                if vals[i] > worst[g.name]["max"]:
                    worst[g.name] = {"max": float(vals[i]), "t": float(ts[i])}
    return _report(pb, layout, y, tau, params, worst, nfev, points_per_unit, rtol)


def _control(layout, sig, k, t0, t1):
    if layout.grid.family == "constant":
        return lambda t, s=sig[k]: s
    return lambda t: sig[k] + (t - t0) / (t1 - t0) * (sig[k + 1] - sig[k])


def _report(pb, layout, y, tau, params, worst, nfev, points_per_unit, rtol) -> dict:
    n = pb.n
    xT, T, q = y[:n], float(tau[-1]), y[n:]
    cost = q[0] + (_call(pb.terminal_cost, T, xT, params)[0] if pb.terminal_cost else 0.0)
    terminal = {name: float(xT[pb.states.index(name)] - v) for name, v in pb.terminal.items()}
    T_lo, T_hi = pb.T_bounds
    horizon = max(T_lo - T, T - T_hi, 0.0)
    canonical = {}
    for i, c in enumerate(pb.canonical):
        val = q[i + 1] + (_call(c.terminal, T, xT, params)[0] if c.terminal else 0.0)
        canonical[c.name] = float(val)
    viol = [max(w["max"], 0.0) for w in worst.values()]
    viol += [abs(e) for e in terminal.values()] + [horizon]
    viol += [abs(v) if c.kind == "eq" else max(v, 0.0) for c, v in zip(pb.canonical, canonical.values())]
    return {
        "cost": float(cost),
        "T": T,
        "x_final": xT.tolist(),
        "terminal_errors": terminal,
        "horizon_violation": float(horizon),
        "constraints": worst,
        "canonical": canonical,
        "max_violation": float(max(viol, default=0.0)),
        "ok": True,
        "nfev": int(nfev),
        "settings": {"method": "DOP853", "rtol": rtol, "points_per_unit": points_per_unit},
    }


def _failed(message: str, t0: float, nfev: int) -> dict:
    return {
        "cost": math.nan,
        "terminal_errors": {},
        "constraints": {},
        "canonical": {},
        "max_violation": math.inf,
        "ok": False,
        "message": f"re-simulation failed on the interval starting at t = {t0:.6g}: {message}",
        "nfev": int(nfev),
    }
