"""The CasADi + IPOPT baseline: direct collocation of the same parameterized problem.

Each problem is written here again, from ``reference/problems.md``, as plain
CasADi expressions — not through cpet's traced functions — so the baseline
shares nothing with cpet but the statement.  The transcription is the one a
competent CasADi user writes (the ``direct_collocation.py`` pattern of the
CasADi examples):

* the horizon is split into p equal control intervals with one control value
  each (piecewise constant, the same parameterization as cpet without time
  scaling); each interval is split into ``n_sub`` collocation elements;
* Legendre–Gauss–Radau collocation of degree ``degree`` (3 by default, order 5),
  state continuity between elements, the cost integral by the collocation
  quadrature;
* path constraints at every collocation point and at the start of every control
  interval (with that interval's control: a mixed constraint jumps there); pure state
  bounds as bounds on the state variables at those points (the Radau end point
  of an element *is* the next element's start, so nothing is imposed twice);
* the whole NLP in SX, IPOPT with the exact Hessian (CasADi's default),
  ``tol`` 1e-8, MUMPS, the objective scaled to order one where it is small.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np

__all__ = ["Spec", "SPECS", "collocate", "solve_casadi"]


@dataclass
class Spec:
    """One optimal control problem as CasADi expressions.

    ``f(t, x, u)`` and ``L(t, x, u)`` return SX; ``path`` is a list of
    ``g(t, x, u)`` (g ≤ 0); ``state_bounds`` (lo, hi) arrays; ``terminal``
    {state index: target}; ``T`` a number (fixed) or None (free, minimized
    when ``min_time``).
    """

    name: str
    n: int
    r: int
    f: Callable
    x0: np.ndarray
    T: float | None
    L: Callable | None = None
    path: list = field(default_factory=list)
    u_bounds: tuple = (-np.inf, np.inf)
    state_bounds: tuple | None = None
    terminal: dict = field(default_factory=dict)
    min_time: bool = False
    T_bounds: tuple = (0.1, 10.0)
    T_guess: float = 1.0
    obj_scale: float = 1.0
    u_guess: float = 0.0
    x_guess: Callable | None = None     # (t) -> state guess
    n_sub: int = 10


def _teo() -> Spec:
    return Spec(
        name="teo", n=2, r=1, T=1.0, x0=np.array([0.0, -1.0]),
        f=lambda t, x, u: ca.vertcat(x[1], -x[1] + u[0]),
        L=lambda t, x, u: x[0] ** 2 + x[1] ** 2 + 0.005 * u[0] ** 2,
        path=[lambda t, x, u: x[1] - 8 * (t - 0.5) ** 2 + 0.5],
        u_bounds=(-20.0, 20.0), obj_scale=1.0,
        n_sub=40,   # verify() max violation: 10 -> 5.7e-6, 20 -> 1.6e-6, 40 -> 6.4e-7 (state constraint on an arc)
    )


def _crane() -> Spec:
    xT = np.array([10.0, 14.0, 0.0, 2.5, 0.0, 0.0])
    x0 = np.array([0.0, 22.0, 0.0, 0.0, -1.0, 0.0])

    def f(t, x, u):
        return ca.vertcat(
            9 * x[3], 9 * x[4], 9 * x[5],
            9 * (u[0] + 17.2656 * x[2]),
            9 * u[1],
            -(9 / x[1]) * (u[0] + 27.0756 * x[2] + 2 * x[4] * x[5]),
        )

    inf = np.inf
    return Spec(
        name="crane", n=6, r=2, T=1.0, x0=x0, f=f,
        L=lambda t, x, u: 4.5 * (x[2] ** 2 + x[5] ** 2),
        u_bounds=(np.array([-2.83374, -0.80865]), np.array([2.83374, 0.71265])),
        state_bounds=(np.array([-inf, -inf, -inf, -2.5, -1.0, -inf]), np.array([inf, inf, inf, 2.5, 1.0, inf])),
        terminal={i: v for i, v in enumerate(xT)},
        obj_scale=100.0,
        x_guess=lambda t: x0 + t * (xT - x0),
        n_sub=2,   # finer meshes (5, 10) made IPOPT take 800+ iterations here; see docs/performance.md
    )


def _rayleigh() -> Spec:
    return Spec(
        name="rayleigh", n=2, r=1, T=4.5, x0=np.array([-5.0, -5.0]),
        f=lambda t, x, u: ca.vertcat(x[1], -x[0] + x[1] * (1.4 - 0.14 * x[1] ** 2) + 4 * u[0]),
        L=lambda t, x, u: u[0] ** 2 + x[0] ** 2,
        path=[lambda t, x, u: u[0] + x[0] / 6],
        obj_scale=0.1,
        n_sub=20,   # verify() max violation: 5 -> 1.3e-5, 10 -> 5.1e-6, 20 -> 3.9e-7
    )


def _robot() -> Spec:
    return Spec(
        name="robot-min-time", n=3, r=1, T=None, x0=np.array([4.0, 0.0, np.pi / 2]),
        f=lambda t, x, u: ca.vertcat(ca.cos(x[2]), ca.sin(x[2]), u[0]),
        u_bounds=(-1.0, 1.0), terminal={0: 0.0, 1: 0.0}, min_time=True,
        T_bounds=(0.1, 10.0), T_guess=5.0, u_guess=1.0, n_sub=4,
    )


SPECS = {s.name: s for s in (_teo(), _crane(), _rayleigh(), _robot())}


def collocate(spec: Spec, p: int, n_sub: int | None = None, degree: int = 3, tol: float = 1e-8):
    """Build the collocation NLP and its IPOPT solver.

    Returns (solver, args, unpack) where ``solver(**args)`` solves and
    ``unpack(x)`` returns (controls [p × r], T, objective).
    """
    n_sub = spec.n_sub if n_sub is None else n_sub
    n, r = spec.n, spec.r
    tau = np.append(0, ca.collocation_points(degree, "radau"))
    C = np.zeros((degree + 1, degree + 1))   # C[j, k]: derivative of basis j at tau_k
    D = np.zeros(degree + 1)                 # basis values at 1
    B = np.zeros(degree + 1)                 # quadrature weights
    for j in range(degree + 1):
        coeff = np.array([1.0])
        for k in range(degree + 1):
            if k != j:
                coeff = np.convolve(coeff, [1.0, -tau[k]]) / (tau[j] - tau[k])
        pol = np.poly1d(coeff)
        D[j] = pol(1.0)
        dpol = np.polyder(pol)
        for k in range(degree + 1):
            C[j, k] = dpol(tau[k])
        B[j] = np.polyint(pol)(1.0)

    t_ = ca.SX.sym("t")
    xs, us_ = ca.SX.sym("x", n), ca.SX.sym("u", r)
    fL = ca.Function("fL", [t_, xs, us_], [spec.f(t_, xs, us_), spec.L(t_, xs, us_) if spec.L else 0])
    g_f = ca.Function("g", [t_, xs, us_], [ca.vertcat(*[g(t_, xs, us_) for g in spec.path])]) if spec.path else None

    ulo = np.broadcast_to(np.asarray(spec.u_bounds[0], dtype=float), (r,))
    uhi = np.broadcast_to(np.asarray(spec.u_bounds[1], dtype=float), (r,))
    xlo, xhi = spec.state_bounds if spec.state_bounds is not None else (np.full(n, -np.inf), np.full(n, np.inf))
    w, w0, lbw, ubw, g, lbg, ubg = [], [], [], [], [], [], []

    def var(name, size, lo, hi, guess):
        v = ca.SX.sym(name, size)
        w.append(v)
        lbw.extend(np.broadcast_to(lo, (size,)))
        ubw.extend(np.broadcast_to(hi, (size,)))
        w0.extend(np.broadcast_to(guess, (size,)))
        return v

    if spec.T is None:
        T = var("T", 1, spec.T_bounds[0], spec.T_bounds[1], spec.T_guess)
        T_guess = spec.T_guess
    else:
        T, T_guess = spec.T, spec.T
    xguess = spec.x_guess or (lambda s: spec.x0)
    N = p * n_sub
    h = T / N
    Xk = var("X0", n, spec.x0, spec.x0, spec.x0)
    J = 0
    U = []
    for k in range(p):
        Uk = var(f"U{k}", r, ulo, uhi, np.clip(spec.u_guess, ulo, uhi))
        U.append(Uk)
        if g_f is not None:   # at the interval's start, with its own control (u jumps there)
            g.append(g_f(k * n_sub * h, Xk, Uk))
            lbg.extend([-np.inf] * len(spec.path))
            ubg.extend([0.0] * len(spec.path))
        for e in range(n_sub):
            i = k * n_sub + e
            t0 = i * h
            Xc = [var(f"X{i}_{j}", n, xlo, xhi, xguess(min(1.0, (i + tau[j + 1]) / N))) for j in range(degree)]
            Xend = D[0] * Xk
            for j in range(1, degree + 1):
                xp = C[0, j] * Xk
                for m in range(degree):
                    xp = xp + C[m + 1, j] * Xc[m]
                fj, Lj = fL(t0 + tau[j] * h, Xc[j - 1], Uk)
                g.append(h * fj - xp)
                lbg.extend([0.0] * n)
                ubg.extend([0.0] * n)
                if g_f is not None:
                    g.append(g_f(t0 + tau[j] * h, Xc[j - 1], Uk))
                    lbg.extend([-np.inf] * len(spec.path))
                    ubg.extend([0.0] * len(spec.path))
                Xend = Xend + D[j] * Xc[j - 1]
                J = J + B[j] * Lj * h
            last = i == N - 1
            lo = [spec.terminal.get(s, xlo[s]) if last else xlo[s] for s in range(n)]
            hi = [spec.terminal.get(s, xhi[s]) if last else xhi[s] for s in range(n)]
            Xk = var(f"X{i + 1}", n, lo, hi, xguess((i + 1) / N))
            g.append(Xend - Xk)
            lbg.extend([0.0] * n)
            ubg.extend([0.0] * n)
    if spec.min_time:
        J = J + T
    nlp = {"x": ca.vertcat(*w), "f": spec.obj_scale * J, "g": ca.vertcat(*g)}
    opts = {
        "ipopt.tol": tol,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "print_time": False,
        "ipopt.max_iter": 3000,
    }
    solver = ca.nlpsol("collocation", "ipopt", nlp, opts)
    args = {"x0": np.array(w0), "lbx": np.array(lbw), "ubx": np.array(ubw), "lbg": np.array(lbg), "ubg": np.array(ubg)}
    u_index = ca.Function("uidx", [nlp["x"]], [ca.horzcat(*U).T])
    T_of = ca.Function("T", [nlp["x"]], [T if spec.T is None else ca.SX(spec.T)])

    def unpack(x):
        return np.asarray(u_index(x)), float(T_of(x)), None

    return solver, args, unpack


def solve_casadi(spec: Spec, p: int, n_sub: int | None = None, degree: int = 3, tol: float = 1e-8) -> dict:
    """Build and solve once; return timings, controls, horizon, objective, iterations."""
    t0 = time.perf_counter()
    solver, args, unpack = collocate(spec, p, n_sub, degree, tol)
    t1 = time.perf_counter()
    sol = solver(**args)
    t2 = time.perf_counter()
    stats = solver.stats()
    U, T, _ = unpack(sol["x"])
    return {
        "build_seconds": t1 - t0,
        "solve_seconds": t2 - t1,
        "total_seconds": t2 - t0,
        "objective": float(sol["f"]) / spec.obj_scale,
        "nit": int(stats.get("iter_count", -1)),
        "success": bool(stats.get("success", False)),
        "return_status": stats.get("return_status", ""),
        "U": U,
        "T": T,
        "n_sub": spec.n_sub if n_sub is None else n_sub,
        "degree": degree,
        "n_variables": int(args["x0"].size),
    }
