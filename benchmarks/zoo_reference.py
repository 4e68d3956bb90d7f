"""Independent reference values for the problem zoo (``cpet.zoo``).

Every zoo problem is written again here, from its published statement, as
plain CasADi expressions (the ``SPECS`` dict below) — nothing is imported from
cpet — and solved with the same parameterization cpet uses without time
scaling: P EQUAL control intervals, one constant control value per interval
(free final time: T a decision variable, every interval T/P long).

Transcription: each control interval is split into ``n_sub`` elements of
Legendre–Gauss–Radau collocation of degree 3 (state continuity between
elements, the running cost by the collocation quadrature); path constraints
g ≤ 0 at every collocation point and at the start of every control interval
with that interval's control (a mixed constraint jumps there); IPOPT with the
exact Hessian, tol 1e-10.  The mesh is refined (n_sub doubled from 2) until
the objective changes by less than 1e-7 relative, or n_sub reaches 128.

The optimal piecewise-constant control is then re-simulated interval by
interval with scipy's DOP853 (rtol 1e-10, atol 1e-12), the cost recomputed,
the path constraints checked on a dense grid (max(200, 10⁴/P) points per
interval, both ends included) and the terminal conditions checked.

    python benchmarks/zoo_reference.py                 # all, zoo P and P = 50
    python benchmarks/zoo_reference.py --only goddard  # merge one into the JSON
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

INF = math.inf
DEG = math.pi / 180
MESH_RTOL = 1e-7
N_SUB_START, N_SUB_MAX, DEGREE = 2, 128, 3
OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", "zoo_reference.json")


@dataclass
class Spec:
    """One problem: f, L(t, x, u, p) and phi, eq(T, x, p) return CasADi expressions.

    ``T`` a number (fixed) or (lo, hi) (free); ``path`` g(t, x, u, p) ≤ 0;
    ``terminal`` {state index: value}; ``eq`` h(T, x(T), p) = 0; ``x_guess(s)``
    for s ∈ [0, 1] (default: x0 → terminal targets, linearly).
    """

    P: int
    n: int
    r: int
    f: Callable
    x0: list
    T: float | tuple
    L: Callable | None = None
    phi: Callable | None = None
    u_bounds: tuple = (-INF, INF)
    path: tuple = ()
    terminal: dict = field(default_factory=dict)
    eq: tuple = ()
    q: int = 0
    p_bounds: tuple = (-INF, INF)
    p_guess: float = 0.0
    T_guess: float = 1.0
    u_guess: float | list | None = None
    x_guess: Callable | None = None
    obj_scale: float = 1.0


# ----------------------------------------------------------------------------- problems
def _robot_arm(t, x, u, p):
    """COPS 3.0 robot arm, L = 5: rho'' = u_rho/L, theta'' = u_theta/I_theta, phi'' = u_phi/I_phi."""
    L = 5.0
    inertia = ((L - x[0]) ** 3 + x[0] ** 3) / 3
    return [x[3], x[4], x[5], u[0] / L, u[1] / (inertia * ca.sin(x[2]) ** 2), u[2] / inertia]


def _goddard(t, x, u, p):
    """COPS 3.0 rocket: D = 310 v² exp(−500 (h − 1)), g = 1/h², c = 0.5."""
    h, v, m = x[0], x[1], x[2]
    drag = 310.0 * v ** 2 * ca.exp(-500.0 * (h - 1.0))
    return [v, (u[0] - drag - m / h ** 2) / m, -u[0] / 0.5]


def _tumor(t, x, u, p):
    """Betts (2010) 10.141: xi 0.084, b 5.85, mu 0.02, d 0.00873, G 0.15."""
    pp, qq = x[0], x[1]
    return [-0.084 * pp * ca.log(pp / qq), qq * (5.85 - (0.02 + 0.00873 * pp ** (2 / 3) + 0.15 * u[0])), u[0]]


_PBAR = ((5.85 - 0.02) / 0.00873) ** 1.5


def _orbit(t, x, u, p):
    """Bryson & Ho orbit raising; u = (radial, tangential) thrust direction."""
    a = 0.1405 / (1 - 0.0749 * t)
    r, vr, vt = x[0], x[2], x[3]
    return [vr, vt / r, vt ** 2 / r - 1 / r ** 2 + a * u[0], -vr * vt / r + a * u[1]]


def _batch(t, x, u, p):
    k1, k2 = 4000 * ca.exp(-2500 / u[0]), 620000 * ca.exp(-5000 / u[0])
    return [-k1 * x[0] ** 2, k1 * x[0] ** 2 - k2 * x[1]]


SPECS: dict[str, Spec] = {
    "bryson-denham": Spec(
        P=20, n=2, r=1, f=lambda t, x, u, p: [x[1], u[0]], x0=[0, 1], T=1.0, L=lambda t, x, u, p: 0.5 * u[0] ** 2,
        u_bounds=(-10, 10), path=(lambda t, x, u, p: x[0] - 1 / 9,), terminal={0: 0, 1: -1}),
    "hull-parameter": Spec(
        P=10, n=1, r=0, q=1, f=lambda t, x, u, p: [p[0]], x0=[1.5], T=5.0, L=lambda t, x, u, p: 0.5 * p[0] ** 2,
        phi=lambda T, x, p: 2.5 * x[0] ** 2, p_bounds=(-10, 10)),
    "hypersensitive-linear": Spec(
        P=20, n=1, r=1, f=lambda t, x, u, p: [-x[0] + u[0]], x0=[1.5], T=10.0,
        L=lambda t, x, u, p: 0.5 * (x[0] ** 2 + u[0] ** 2), u_bounds=(-50, 50), terminal={0: 1.0}),
    "min-time-double-integrator-2d": Spec(
        P=20, n=4, r=2, f=lambda t, x, u, p: [x[2], x[3], u[0], u[1]], x0=[0, 0, 0, 0], T=(1.0, 100.0), T_guess=30.0,
        phi=lambda T, x, p: T, u_bounds=(-1, 1), terminal={0: -100, 1: 100, 2: 0, 3: 0}),
    "brachistochrone": Spec(
        P=20, n=3, r=1, x0=[0, 10, 0], T=(0.5, 10.0), T_guess=2.0, phi=lambda T, x, p: T,
        f=lambda t, x, u, p: [x[2] * ca.sin(u[0]), -x[2] * ca.cos(u[0]), 9.80665 * ca.cos(u[0])],
        u_bounds=(0.01 * DEG, 179.9 * DEG), terminal={0: 10, 1: 5}),
    "moon-lander": Spec(
        P=20, n=3, r=1, f=lambda t, x, u, p: [x[1], -1 + u[0] / x[2], -u[0] / 2.349], x0=[1, -0.783, 1],
        T=(0.1, 3.0), T_guess=1.5, L=lambda t, x, u, p: u[0], u_bounds=(0, 1.227), terminal={0: 0, 1: 0}),
    "van-der-pol": Spec(
        P=20, n=2, r=1, f=lambda t, x, u, p: [(1 - x[1] ** 2) * x[0] - x[1] + u[0], x[0]], x0=[0, 1], T=5.0,
        L=lambda t, x, u, p: x[0] ** 2 + x[1] ** 2 + u[0] ** 2, u_bounds=(-0.3, 1.0)),
    "van-der-pol-state": Spec(
        P=20, n=2, r=1, f=lambda t, x, u, p: [x[1], (1 - x[0] ** 2) * x[1] - x[0] + u[0]], x0=[1, 0], T=5.0,
        L=lambda t, x, u, p: u[0] ** 2 + x[0] ** 2 + x[1] ** 2, u_bounds=(-10, 10),
        path=(lambda t, x, u, p: -0.4 - x[1],)),
    "rayleigh-mixed": Spec(
        P=20, n=2, r=1, f=lambda t, x, u, p: [x[1], -x[0] + x[1] * (1.4 - 0.14 * x[1] ** 2) + 4 * u[0]],
        x0=[-5, -5], T=4.5, L=lambda t, x, u, p: u[0] ** 2 + x[0] ** 2, u_bounds=(-10, 10),
        path=(lambda t, x, u, p: u[0] + x[0] / 6,), obj_scale=0.1),
    "hypersensitive": Spec(
        P=50, n=1, r=1, f=lambda t, x, u, p: [-x[0] ** 3 + u[0]], x0=[1.5], T=50.0,
        L=lambda t, x, u, p: 0.5 * (x[0] ** 2 + u[0] ** 2), u_bounds=(-50, 50), terminal={0: 1.0}),
    "goddard": Spec(
        P=20, n=3, r=1, f=_goddard, x0=[1, 0, 1], T=(0.05, 0.5), T_guess=0.2, phi=lambda T, x, p: -x[0],
        u_bounds=(0, 3.5), terminal={2: 0.6}),
    "linear-tangent-steering": Spec(
        P=20, n=4, r=1, f=lambda t, x, u, p: [x[2], x[3], 100 * ca.cos(u[0]), 100 * ca.sin(u[0])],
        x0=[0, 0, 0, 0], T=(0.1, 2.0), T_guess=1.0, phi=lambda T, x, p: T, u_bounds=(-math.pi / 2, math.pi / 2),
        terminal={1: 5, 2: 45, 3: 0}),
    "orbit-raising": Spec(
        P=20, n=4, r=2, f=_orbit, x0=[1, 0, 0, 1], T=3.32, phi=lambda T, x, p: -x[0], u_bounds=(-1, 1),
        path=(lambda t, x, u, p: u[0] ** 2 + u[1] ** 2 - 1,), terminal={2: 0},
        eq=(lambda T, x, p: x[3] - ca.sqrt(1 / x[0]),), x_guess=lambda s: [1 + 0.5 * s, 2.5 * s, 0, 1 - 0.2 * s]),
    "robot-arm": Spec(
        P=20, n=6, r=3, f=_robot_arm, x0=[4.5, 0, math.pi / 4, 0, 0, 0], T=(1.0, 20.0), T_guess=10.0,
        phi=lambda T, x, p: T, u_bounds=(-1, 1), terminal={0: 4.5, 1: 2 * math.pi / 3, 2: math.pi / 4, 3: 0, 4: 0, 5: 0}),
    "hanging-chain": Spec(
        P=20, n=3, r=1, x0=[1, 0, 0], T=1.0, phi=lambda T, x, p: x[1], u_bounds=(-50, 50), terminal={0: 3, 2: 4},
        f=lambda t, x, u, p: [u[0], x[0] * ca.sqrt(1 + u[0] ** 2), ca.sqrt(1 + u[0] ** 2)]),
    "catalyst-mixing": Spec(
        P=20, n=2, r=1, x0=[1, 0], T=1.0, phi=lambda T, x, p: -1 + x[0] + x[1], u_bounds=(0, 1),
        f=lambda t, x, u, p: [u[0] * (10 * x[1] - x[0]), u[0] * (x[0] - 10 * x[1]) - (1 - u[0]) * x[1]]),
    "batch-reactor": Spec(
        P=20, n=2, r=1, f=_batch, x0=[1, 0], T=1.0, phi=lambda T, x, p: -x[1], u_bounds=(298, 398)),
    "tumor-antiangiogenesis": Spec(
        P=20, n=3, r=1, f=_tumor, x0=[_PBAR / 2, _PBAR / 4, 0], T=(0.1, 5.0), T_guess=1.0, phi=lambda T, x, p: x[0],
        u_bounds=(0, 75), path=(lambda t, x, u, p: x[2] - 15,), obj_scale=1e-4),
}


# ----------------------------------------------------------------------------- collocation
def radau(degree: int):
    """Radau points with 0 prepended; C[j, k] = l_j'(tau_k), D[j] = l_j(1), B[j] = ∫_0^1 l_j."""
    tau = np.append(0, ca.collocation_points(degree, "radau"))
    C, D, B = np.zeros((degree + 1, degree + 1)), np.zeros(degree + 1), np.zeros(degree + 1)
    for j in range(degree + 1):
        coeff = np.array([1.0])
        for k in range(degree + 1):
            if k != j:
                coeff = np.convolve(coeff, [1.0, -tau[k]]) / (tau[j] - tau[k])
        pol = np.poly1d(coeff)
        D[j], B[j] = pol(1.0), np.polyint(pol)(1.0)
        C[j] = np.polyder(pol)(tau)
    return tau, C, D, B


def functions(spec: Spec) -> dict:
    """ca.Function of every part of the statement: f and L, path g, terminal cost and equalities."""
    t, T = ca.SX.sym("t"), ca.SX.sym("T")
    x, u, p = ca.SX.sym("x", spec.n), ca.SX.sym("u", spec.r), ca.SX.sym("p", spec.q)
    L = spec.L(t, x, u, p) if spec.L else ca.SX(0)
    out = {"fL": ca.Function("fL", [t, x, u, p], [ca.vertcat(*spec.f(t, x, u, p)), L])}
    if spec.path:
        out["g"] = ca.Function("g", [t, x, u, p], [ca.vertcat(*[g(t, x, u, p) for g in spec.path])])
    out["phi"] = ca.Function("phi", [T, x, p], [spec.phi(T, x, p) if spec.phi else ca.SX(0)])
    if spec.eq:
        out["eq"] = ca.Function("eq", [T, x, p], [ca.vertcat(*[h(T, x, p) for h in spec.eq])])
    return out


class _NLP:
    """Decision variables and constraints with their bounds and guesses."""

    def __init__(self):
        self.w, self.lbw, self.ubw, self.w0, self.g, self.lbg, self.ubg = [], [], [], [], [], [], []

    def var(self, size, lo, hi, guess):
        v = ca.SX.sym(f"w{len(self.w)}", size)
        self.w.append(v)
        for store, val in ((self.lbw, lo), (self.ubw, hi), (self.w0, guess)):
            store.extend(np.broadcast_to(np.asarray(val, dtype=float), (size,)))
        return v

    def con(self, expr, lo, hi):
        self.g.append(expr)
        self.lbg.extend([lo] * expr.shape[0])
        self.ubg.extend([hi] * expr.shape[0])


def _terminal_bounds(spec: Spec, last: bool):
    lo, hi = np.full(spec.n, -INF), np.full(spec.n, INF)
    if last:
        for i, v in spec.terminal.items():
            lo[i] = hi[i] = v
    return lo, hi


def _horizon(nlp: _NLP, spec: Spec, P: int, guess: dict, time_scaled: bool):
    """T and the P control-interval durations: T/P each, or (time scaling) P decisions d_k ≥ 0
    with Σ d_k = T (T fixed, or within its bounds when free)."""
    free = isinstance(spec.T, tuple)
    if not time_scaled:
        T = nlp.var(1, spec.T[0], spec.T[1], guess["T"]) if free else spec.T
        return T, [T / P] * P
    d = nlp.var(P, 0.0, spec.T[1] if free else spec.T, guess.get("d", np.full(P, guess["T"] / P)))
    T = ca.sum1(d)
    nlp.con(T, *(spec.T if free else (spec.T, spec.T)))
    return T, [d[k] for k in range(P)]


def transcribe(spec: Spec, P: int, n_sub: int, guess: dict, time_scaled: bool = False):
    """The collocation NLP; returns (nlp, bounds and start, unpack(w) -> U, T, p, s, X, d).

    ``time_scaled``: the control intervals' durations d_k are decisions (cpet's time scaling:
    switching times free), each interval's n_sub elements d_k/n_sub long."""
    tau, C, D, B = radau(DEGREE)
    F, nlp = functions(spec), _NLP()
    T, durations = _horizon(nlp, spec, P, guess, time_scaled)
    p = nlp.var(spec.q, spec.p_bounds[0], spec.p_bounds[1], guess["p"])
    N = P * n_sub
    X = nlp.var(spec.n, spec.x0, spec.x0, spec.x0)
    J, Us, states, s_of, t_k = 0, [], [X], [0.0], 0
    for k in range(P):
        h = durations[k] / n_sub
        U = nlp.var(spec.r, spec.u_bounds[0], spec.u_bounds[1], guess["U"][k])
        Us.append(U)
        if "g" in F:
            nlp.con(F["g"](t_k, X, U, p), -INF, 0.0)
        for e in range(n_sub):
            i = k * n_sub + e
            Xc = [nlp.var(spec.n, -INF, INF, guess["x"]((i + tau[j + 1]) / N)) for j in range(DEGREE)]
            for j in range(1, DEGREE + 1):
                slope = C[0, j] * X + sum(C[m + 1, j] * Xc[m] for m in range(DEGREE))
                fj, Lj = F["fL"](t_k + (e + tau[j]) * h, Xc[j - 1], U, p)
                nlp.con(h * fj - slope, 0.0, 0.0)
                if "g" in F:
                    nlp.con(F["g"](t_k + (e + tau[j]) * h, Xc[j - 1], U, p), -INF, 0.0)
                J = J + B[j] * Lj * h
            end = D[0] * X + sum(D[j] * Xc[j - 1] for j in range(1, DEGREE + 1))
            X = nlp.var(spec.n, *_terminal_bounds(spec, i == N - 1), guess["x"]((i + 1) / N))
            nlp.con(end - X, 0.0, 0.0)
            states += Xc + [X]
            s_of += [(i + tau[j]) / N for j in range(1, DEGREE + 1)] + [(i + 1) / N]
        t_k = t_k + durations[k]
    J = J + F["phi"](T, X, p)
    if "eq" in F:
        nlp.con(F["eq"](T, X, p), 0.0, 0.0)
    w = ca.vertcat(*nlp.w)
    problem = {"x": w, "f": spec.obj_scale * J, "g": ca.vertcat(*nlp.g)}
    args = {"x0": np.array(nlp.w0), "lbx": np.array(nlp.lbw), "ubx": np.array(nlp.ubw),
            "lbg": np.array(nlp.lbg), "ubg": np.array(nlp.ubg)}
    U_all = ca.horzcat(*Us).T if spec.r else ca.SX(P, 0)
    unpack = ca.Function("unpack", [w], [U_all, ca.SX(T), p, ca.horzcat(*states), ca.vertcat(*durations)])
    return problem, args, unpack, np.array(s_of)


def first_guess(spec: Spec, P: int) -> dict:
    """x0 → terminal targets linearly (or the spec's guess), u at the box midpoint (0 if unbounded)."""
    lo, hi = (np.broadcast_to(np.asarray(b, dtype=float), (spec.r,)) for b in spec.u_bounds)
    mid = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), np.clip(0.0, lo, hi))
    u = mid if spec.u_guess is None else np.broadcast_to(np.asarray(spec.u_guess, dtype=float), (spec.r,))
    x0, xT = np.asarray(spec.x0, dtype=float), np.asarray(spec.x0, dtype=float).copy()
    for i, v in spec.terminal.items():
        xT[i] = v
    x_guess = spec.x_guess or (lambda s: x0 + s * (xT - x0))
    return {"T": spec.T_guess if isinstance(spec.T, tuple) else spec.T, "p": spec.p_guess,
            "U": np.tile(u, (P, 1)), "x": x_guess}


def solve_once(spec: Spec, P: int, n_sub: int, guess: dict, time_scaled: bool = False) -> dict:
    """One IPOPT solve of the collocation NLP; the result carries a guess for a finer mesh (or for
    the time-scaled NLP: the interval durations ``d``)."""
    problem, args, unpack, s = transcribe(spec, P, n_sub, guess, time_scaled)
    opts = {"ipopt.tol": 1e-10, "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
            "ipopt.max_iter": 3000, "ipopt.max_cpu_time": 600.0}
    solver = ca.nlpsol("zoo", "ipopt", problem, opts)
    sol = solver(**args)
    stats = solver.stats()
    U, T, p, X, d = (np.asarray(v, dtype=float) for v in unpack(sol["x"]))
    T, X, d = float(T.ravel()[0]), X.reshape(spec.n, -1), d.reshape(-1)
    interp = lambda si: np.array([np.interp(si, s, X[i]) for i in range(spec.n)])  # noqa: E731
    return {"objective": float(sol["f"]) / spec.obj_scale, "status": stats.get("return_status", ""),
            "success": bool(stats.get("success", False)), "iterations": int(stats.get("iter_count", -1)),
            "U": U.reshape(P, spec.r), "T": T, "p": p.reshape(-1), "d": d,
            "guess": {"T": T, "p": p.reshape(-1), "U": U.reshape(P, spec.r), "x": interp, "d": d}}


# ----------------------------------------------------------------------------- re-simulation
def resimulate(spec: Spec, U: np.ndarray, T: float, p: np.ndarray, d: np.ndarray | None = None) -> dict:
    """DOP853 interval by interval (P equal intervals, or the durations ``d``); cost, dense-grid
    path violation, terminal error."""
    F = functions(spec)
    P, n = U.shape[0], spec.n
    knots = np.linspace(0.0, T, P + 1) if d is None else np.concatenate([[0.0], np.cumsum(d)])
    m = max(200, 10_000 // P)
    y, worst = np.append(np.asarray(spec.x0, dtype=float), 0.0), -INF
    for k in range(P):
        if knots[k + 1] <= knots[k]:
            continue                  # a collapsed interval: its control never acts

        def rhs(t, yy, k=k):
            fv, Lv = F["fL"](t, yy[:n], U[k], p)
            return np.append(np.asarray(fv, dtype=float).ravel(), float(Lv))

        sol = solve_ivp(rhs, (knots[k], knots[k + 1]), y, method="DOP853", rtol=1e-10, atol=1e-12, dense_output=True)
        if "g" in F:
            ts = np.linspace(knots[k], knots[k + 1], m)
            gmap = F["g"].map(m)
            vals = np.asarray(gmap(ts[None, :], sol.sol(ts)[:n], np.tile(U[k][:, None], m), np.tile(p[:, None], m)))
            worst = max(worst, float(vals.max()))
        y = sol.y[:, -1]
    xT = y[:n]
    errs = [abs(xT[i] - v) for i, v in spec.terminal.items()]
    if "eq" in F:
        errs += list(np.abs(np.asarray(F["eq"](T, xT, p), dtype=float).ravel()))
    return {"resimulated_cost": float(F["phi"](T, xT, p)) + float(y[n]),
            "max_violation": max(0.0, worst) if "g" in F else 0.0,
            "max_path_value": worst if "g" in F else None,
            "terminal_error": float(max(errs, default=0.0))}


def reference(spec: Spec, P: int) -> dict:
    """Refine n_sub until the objective settles (1e-7 relative); re-simulate the last control."""
    start, guess, history, prev, n_sub = time.perf_counter(), first_guess(spec, P), [], None, N_SUB_START
    while True:
        res = solve_once(spec, P, n_sub, guess)
        history.append({"n_sub": n_sub, "objective": res["objective"], "status": res["status"],
                        "iterations": res["iterations"]})
        converged = (prev is not None and res["success"] and prev["success"]
                     and abs(res["objective"] - prev["objective"]) <= MESH_RTOL * abs(res["objective"]))
        if converged or 2 * n_sub > N_SUB_MAX:
            break
        prev, guess, n_sub = res, res["guess"], 2 * n_sub
    check = resimulate(spec, res["U"], res["T"], res["p"])
    return {"P": P, "objective": res["objective"], **check, "T": res["T"], "params": res["p"].tolist(),
            "u_min": res["U"].min(axis=0).tolist() if spec.r else [], "u_max": res["U"].max(axis=0).tolist() if spec.r else [],
            "controls": res["U"].tolist(),
            "mesh": {"degree": DEGREE, "n_sub": n_sub, "converged": bool(converged), "history": history},
            "ipopt_status": res["status"], "seconds": time.perf_counter() - start}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="problem names (default: all); results are merged into --json")
    ap.add_argument("--json", default=OUT)
    ap.add_argument("--no-p50", action="store_true", help="skip the extra P = 50 solve")
    args = ap.parse_args()
    data = {}
    if args.only and os.path.exists(args.json):
        with open(args.json) as fh:
            data = json.load(fh)
    data.setdefault("benchmark", "zoo_reference")
    data["settings"] = {"collocation": f"Radau degree {DEGREE}", "n_sub": f"{N_SUB_START}, doubled to {N_SUB_MAX}",
                        "mesh_rtol": MESH_RTOL, "ipopt_tol": 1e-10, "resimulation": "DOP853 rtol 1e-10 atol 1e-12",
                        "dense_points_per_interval": "max(200, 10000 // P)", "casadi": ca.__version__}
    problems = data.setdefault("problems", {})
    for name in args.only or SPECS:
        spec = SPECS[name]
        rec = reference(spec, spec.P)
        if spec.P != 50 and not args.no_p50:
            rec["at_P50"] = reference(spec, 50)
        problems[name] = rec
        extra = rec.get("at_P50", {})
        print(f"{name:32s} P={spec.P:3d} J={rec['resimulated_cost']:.10g} viol={rec['max_violation']:.1e} "
              f"term={rec['terminal_error']:.1e} n_sub={rec['mesh']['n_sub']} {rec['ipopt_status']} {rec['seconds']:.1f}s"
              + (f" | P=50 J={extra['resimulated_cost']:.10g} {extra['ipopt_status']}" if extra else ""), flush=True)
        os.makedirs(os.path.dirname(args.json), exist_ok=True)
        with open(args.json, "w") as fh:
            json.dump(data, fh, indent=1)


if __name__ == "__main__":
    main()
