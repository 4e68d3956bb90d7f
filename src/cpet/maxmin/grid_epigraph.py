"""The epigraph form at the grid points, solved by IPOPT with the exact Hessian: a fast δ and control.

    maximize δ over (z, δ)  s.t.  δ − g_i(t_j, x_j, u_j) + η_i ≤ 0   (every clearance, (3.6) at the points)
                                  h_l(t_j, x_j, u_j) + η_l ≤ 0       (every hard path constraint)
                                  terminal, horizon (3.10) and canonical constraints,

with t_j every RK step point of the sweep (each step's start with its first stage control, each
interval's end with its own control) and η the between-grid margins (as ``strategies.margins``),
zero at first.  With ``rounds`` > 1, verify() re-simulates each solution on its dense grid; where
a constraint reaches further there than its bound, its η is raised by that gap, a terminal target
the RK grid misses is shifted by its defect (as ``strategies.defect``), and the NLP is solved
again from the last point.

The sweep is the RK step function of ``cpet.evaluate``, one SX function per interval called p times
in an MX graph; IPOPT gets the exact Hessian of the Lagrangian by CasADi's AD of it.  With
``formulation="multiple-shooting"`` (the default) the states at the interior interval boundaries
are decisions too, tied by continuity rows as in ``cpet.shooting`` (the integrals are not lifted:
each interval integrates its own part), so that Hessian is block-sparse; "single-shooting"
integrates once from x0.  The NLP's δ
proves nothing by itself: the δ reported is the smallest clearance of the dense-grid re-simulation,
and Algorithm 3.1 (``bisection.confirm_bisection``) starts from the control to bracket the root of
Ψ around it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import interrupts
from ..errors import OptionsError, ProblemError
from ..evaluate import _output_function, _path_function, _point_function, _step_function
from ..grid import ControlGrid
from ..guess import initial_z
from ..integrate import tableau
from ..nlp.ipopt import _StopOnCtrlC
from ..shooting import boundary_scales, boundary_start, start_times
from ..strategies.direct import base_functionals
from ..verify import verify
from .problem import MaxMin, clearance_indices
from .report import hard_violation

__all__ = ["GridEpigraph", "grid_epigraph", "FORMULATIONS"]

FORMULATIONS = ("multiple-shooting", "single-shooting")

#: A start near the optimum (``warm=True``): a small initial barrier parameter and the start kept
#: within 1e-9 of its bounds.  Measured on robot-one-obstacle, p = 20 × 80 steps, from the 20-step
#: solution: 155 iterations instead of 184.
WARM = {"ipopt.mu_init": 1e-6, "ipopt.bound_push": 1e-9, "ipopt.bound_frac": 1e-9}
_BUILT: dict = {}     # (id of the MaxMin, grid key) -> _GridNLP


@dataclass(frozen=True)
class GridEpigraph:
    """What ``grid_epigraph`` reached.

    ``z``: the decision vector of the auxiliary layout (σ, θ, params); ``delta``: the smallest
    clearance of verify()'s re-simulation (dense grid), −inf when it failed; ``delta_grid``: the
    NLP's δ; ``hard``: the re-simulated violation of everything but the clearances;
    ``success``: hard ≤ tol and IPOPT converged (or stopped acceptably); ``rounds``: NLP solves;
    ``margins``: the final η; ``ipopt``: IPOPT's last return status; ``seconds``: build and solves.
    """

    z: np.ndarray
    delta: float
    delta_grid: float
    hard: float
    success: bool
    rounds: int
    iterations: int
    margins: tuple
    ipopt: str
    build_seconds: float
    seconds: float


@dataclass
class _GridNLP:
    solver: ca.Function
    rows: ca.Function        # (z, data) -> (path values at the step points [ng × N], final state x(T))
    layout: object
    fs: object
    scale: np.ndarray        # typical magnitude of each variable: z entries, then δ
    clear: list
    hard: list
    build_seconds: float
    n_lift: int = 0          # boundary states among the variables (multiple shooting), else 0


def _build(mm: MaxMin, grid: ControlGrid, delta_scale: float, ipopt_tol: float, maxiter: int, warm: bool,
           lifted: bool = True) -> _GridNLP:
    """The scaled NLP in x = (z/D, δ/s, X/S) and its IPOPT solver (built once per MaxMin, grid and settings).

    Rows: the problem's own constraints F (terminal, horizon, canonical), then the path values of
    every interval's m + 1 points, interval by interval: x_δ + (−g_i + η_i)/s for a clearance,
    h_l + η_l for a hard constraint; lifted, then the continuity rows (I_k(X_k) − X_{k+1})/S of the
    boundary states X (scales S, a parameter).  The sweep is one SX function of an interval called
    p times in an MX graph, so CasADi's exact Hessian of the Lagrangian is built from per-interval SX
    derivatives (milliseconds to build, where the inlined graph took seconds).
    """
    key = (id(mm), grid.key(), delta_scale, ipopt_tol, maxiter, warm, lifted)
    if key in _BUILT and _BUILT[key][0] is mm:
        return _BUILT[key][1]      # [2]: the iteration callback, kept alive with its solver
    start = time.perf_counter()
    aux = mm.auxiliary()
    layout = grid.layout(aux)
    if layout.waypoint_k:
        raise ProblemError("grid_epigraph: problems with waypoints are not supported; use "
                           "MaxminPlan(method='bisection').")
    fs, J = base_functionals(layout)
    fs.set_objective(J)                 # outputs[0]: the (empty) cost; the constraints follow
    clear = clearance_indices(aux)
    hard = [i for i in range(len(aux.path)) if i not in clear]
    D = np.append(layout.typical(), delta_scale)
    ng, points = len(aux.path), grid.steps + 1
    c = np.array([1.0 / delta_scale if i in clear else 1.0 for i in range(ng)])
    mask = np.array([1.0 if i in clear else 0.0 for i in range(ng)])
    parts = _Parts(fs, layout, D, np.tile(c, points * grid.p), np.tile(mask, points * grid.p))
    n_lift = aux.n * (grid.p - 1) if lifted else 0
    x, par = ca.MX.sym("x", layout.n + 1 + n_lift), ca.MX.sym("par", fs.n_data + ng + n_lift)
    nlp = {"x": x, "p": par, "f": -x[layout.n], "g": parts.scaled_rows(x, par, lifted)}
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": ipopt_tol,
            "ipopt.max_iter": maxiter, "ipopt.mu_strategy": "adaptive", "show_eval_warnings": False,
            **(WARM if warm else {})}
    opts["iteration_callback"] = _StopOnCtrlC(x.numel(), nlp["g"].numel(), par.numel())
    solver = ca.nlpsol("cpet_grid_epigraph", "ipopt", nlp, opts)
    z, data = ca.MX.sym("z", layout.n), ca.MX.sym("data", fs.n_data)
    G, yT, X = parts.rows(z, data, boundaries=True)
    out = _GridNLP(solver, ca.Function("rows", [z, data], [G, yT[: aux.n], X]), layout, fs, D, clear, hard,
                   time.perf_counter() - start, n_lift)
    _BUILT.clear()
    _BUILT[key] = (mm, out, opts["iteration_callback"])
    return out


class _Parts:
    """The sweep y_{k+1} = I(y_k, v_k) with the path values at interval k's points (``_interval_points``),
    v_k = (σ_k, σ_{k+1}, θ_k, params) from z as in ``cpet.hessian``; and the NLP's rows from it."""

    def __init__(self, fs, layout, D, c, mask):
        from ..hessian import _interval_inputs

        self.fs, self.layout, self.D, self.c, self.mask = fs, layout, D, c, mask
        self.n, self.p = layout.problem.n, layout.grid.p
        self.V, _ = _interval_inputs(fs)
        self.interval = _interval_points(fs, layout)
        self.ny = self.interval.size1_in(0)
        yp, zs, data = ca.SX.sym("yp", self.ny), ca.SX.sym("z", layout.n), ca.SX.sym("data", fs.n_data)
        _, _, params = layout.split(zs, data[self.n])
        F = _output_function(fs)(yp[self.n], yp[:self.n], params, ca.SX(0, 1), ca.SX(0, 1), yp[self.n + 1:],
                                 data[self.n + 1:], data[self.n], ca.SX(0, 1), ca.SX(self.n, 0))[1:]
        self.phi = ca.Function("phi", [yp, zs, data], [F])

    def rows(self, z, data, boundaries: bool = False):
        """(path values [ng × p(m+1)], y(T)) of z's sweep from x0; with ``boundaries`` also the states
        at the interior boundaries [n × (p − 1)]."""
        Vk = self.V(z, data)
        y, g, X = ca.vertcat(data[: self.n], 0, ca.MX.zeros(self.ny - self.n - 1)), [], []
        for k in range(self.p):
            y, gk = self.interval(y, Vk[:, k])
            g.append(gk)
            X.append(y[: self.n])
        G = ca.reshape(ca.vertcat(*g), len(self.layout.problem.path), -1)
        return (G, y, ca.horzcat(*X[:-1])) if boundaries else (G, y)

    def lifted_rows(self, z, X, data):
        """(path values, y(T), continuity residuals [n × (p − 1)]) with interval k started from the
        boundary state X_k (X_0 = x0) at t_k = Σ_{j<k} θ_j / p, its integrals from 0 and summed."""
        Vk, n, nq = self.V(z, data), self.n, self.ny - self.n - 1
        t_k = start_times(Vk[2 * self.layout.problem.r, :], self.p)
        starts = ca.vertcat(ca.horzcat(data[:n], X), t_k, ca.MX.zeros(nq, self.p))
        g, ends = [], []
        for k in range(self.p):
            yk, gk = self.interval(starts[:, k], Vk[:, k])
            g.append(gk)
            ends.append(yk)
        E = ca.horzcat(*ends)
        y = ca.vertcat(E[: n + 1, self.p - 1], ca.sum2(E[n + 1:, :]))
        return ca.reshape(ca.vertcat(*g), len(self.layout.problem.path), -1), y, E[:n, : self.p - 1] - X

    def scaled_rows(self, x, par, lifted: bool):
        """The scaled NLP's constraint rows (``_build``)."""
        D, nd, nz, ng = self.D, self.fs.n_data, self.layout.n, len(self.layout.problem.path)
        z, data, eta = x[:nz] * D[:-1], par[:nd], par[nd:nd + ng]
        if lifted:
            S = ca.reshape(par[nd + ng:], self.n, -1)
            G, yp, gap = self.lifted_rows(z, ca.reshape(x[nz + 1:], self.n, -1) * S, data)
        else:
            G, yp = self.rows(z, data)
        reps = self.c.size // max(eta.numel(), 1)
        rows = ca.vertcat(self.phi(yp, z, data), x[nz] * self.mask + self.c * (ca.vec(G) + ca.repmat(eta, reps, 1)))
        return ca.vertcat(rows, ca.vec(gap / S)) if lifted else rows


def _interval_points(fs, layout) -> ca.Function:
    """SX (y, v) -> (y at the interval's end, the path values at its m + 1 points) with
    v = (σ_k, σ_{k+1}, θ_k, params, e) as in ``cpet.hessian``: the RK steps of ``cpet.evaluate``,
    g at each step's start with its first stage control and at the end with the interval's own."""
    pb, grid = layout.problem, layout.grid
    tab, fam, n, p, m, r = tableau(grid.scheme), grid.family, pb.n, grid.p, grid.steps, pb.r
    step_f = _step_function(_point_function(fs), tab, layout, 1.0 / (p * m))
    path_f = _path_function(fs)
    ny, none = n + 1 + len(fs.integrands), ca.SX(0, 1)
    npar = len(pb.params)
    y0 = ca.SX.sym("y", ny)
    v = ca.SX.sym("v", 2 * r + 1 + npar + (layout.slices["extra"].stop - layout.slices["extra"].start))
    sk, sk1, th, par = v[:r], v[r:2 * r], v[2 * r], v[2 * r + 1:2 * r + 1 + npar]
    y, cols = y0, []
    for j in range(m):
        us = ca.horzcat(*[fam.stage(sk, sk1, (j + cc) / m) for cc in tab.c])
        cols.append(path_f(y[n], y[:n], us[:, 0], par, none, none))
        y = step_f(y, us, th, par, none, none)
    cols.append(path_f(y[n], y[:n], fam.stage(sk, sk1, 1.0), par, none, none))
    return ca.Function("interval_points", [y0, v], [y, ca.vertcat(*cols)])


def grid_epigraph(mm: MaxMin, grid: ControlGrid, guess=None, *, tol: float = 1e-6, rounds: int = 1,
                  ipopt_tol: float = 1e-8, maxiter: int = 3000, verify_points: int = 10_000,
                  warm: bool = False, formulation: str = "multiple-shooting") -> GridEpigraph:
    """Maximize δ in epigraph form at the grid points (module docstring), from ``guess``.

    ``guess``: as ``solve``'s (constant, u(t), Solution, or a decision vector of the auxiliary
    layout).  ``rounds``: NLP solves at most (the first, then one per margin or target update).
    Measured on robot-one-obstacle (p = 20, three starts): the margin rounds lowered the verified δ
    from 0.5568794 to 0.5568613 and tripled the iterations, so one round is the default; the
    bisection that follows judges the control on the dense grid anyway.  ``formulation``:
    "multiple-shooting" (boundary states lifted, module docstring) or "single-shooting".
    """
    if formulation not in FORMULATIONS:
        raise OptionsError(f"grid_epigraph: formulation got {formulation!r}; use one of {FORMULATIONS} "
                           "(multiple shooting, the default, lifts the interval-boundary states).")
    t0 = time.perf_counter()
    aux = mm.auxiliary()
    layout0 = grid.layout(aux)
    z = initial_z(layout0, guess)[: layout0.n]
    s = max(abs(_start_clearance(mm, grid, z)), 1.0)
    g = _build(mm, grid, s, ipopt_tol, maxiter, warm, lifted=formulation == "multiple-shooting" and grid.p > 1)
    lay, names = g.layout, [aux.path[i].name for i in range(len(aux.path))]
    data = np.array(g.fs.data_vector(), dtype=float)
    eta = np.zeros(len(aux.path))
    lbz, ubz = lay.bounds()
    lo, hi = mm.delta_bounds
    Gz, _, X = g.rows(z, data)
    X, S = _boundary_start(aux, np.asarray(X), g.n_lift)
    inf = np.full(g.n_lift, np.inf)
    lbx, ubx = np.concatenate([np.append(lbz, lo) / g.scale, -inf]), np.concatenate([np.append(ubz, hi) / g.scale, inf])
    zeros = np.zeros(_n_point_rows(g) + g.n_lift)
    lbg = np.concatenate([g.fs.bounds_g[0], np.full(_n_point_rows(g), -np.inf), zeros[:g.n_lift]])
    ubg = np.concatenate([g.fs.bounds_g[1], zeros])
    delta = float(np.clip(np.min(-np.asarray(Gz)[g.clear]), lo, hi))
    x0, lam = np.concatenate([np.append(np.clip(z, lbz, ubz), delta) / g.scale, X / S]), None
    best, its, status = None, 0, ""
    for r in range(1, rounds + 1):
        args = dict(x0=x0, p=np.concatenate([data, eta, S]), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        if lam is not None:
            args.update(lam_x0=lam[0], lam_g0=lam[1])
        try:
            sol = g.solver(**args)
        except KeyboardInterrupt:       # a Ctrl-C inside CasADi: the iteration callback stops IPOPT
            sol = None
        interrupts.check()
        stats = g.solver.stats()
        its += int(stats.get("iter_count", 0))
        status = stats.get("return_status", "")
        x = np.asarray(sol["x"]).reshape(-1)
        zr = np.clip(x[:lay.n] * g.scale[:-1], lbz, ubz)
        ver = verify(aux, lay, zr, points_per_unit=verify_points, tol=tol)
        achieved = min(-ver.constraints[names[i]].max for i in g.clear) if ver.ok else -np.inf
        hard = hard_violation(ver, mm.names) if ver.ok else np.inf
        ok = status in ("Solve_Succeeded", "Solved_To_Acceptable_Level") and hard <= tol
        here = GridEpigraph(zr, float(achieved), float(x[lay.n] * g.scale[-1]), float(hard), bool(ok), r, its,
                            tuple(eta.tolist()), status, g.build_seconds, 0.0)
        if best is None or (here.success, here.delta) > (best.success, best.delta):
            best = here
        if not ver.ok:
            break
        moved = _margins(g, ver, names, eta, tol, here.delta_grid) | _targets(g, aux, zr, data, ver, tol)
        if not moved:
            break
        x0, lam = x, (np.asarray(sol["lam_x"]).reshape(-1), np.asarray(sol["lam_g"]).reshape(-1))
    return GridEpigraph(**{**best.__dict__, "rounds": r, "iterations": its, "seconds": time.perf_counter() - t0})


def _boundary_start(aux, X: np.ndarray, n_lift: int) -> tuple[np.ndarray, np.ndarray]:
    """(the boundary states' start, their scales S), each a vector in column order; empty in single
    shooting: as the lifted NLP of ``cpet.shooting`` starts and scales them (``boundary_start``,
    ``boundary_scales``) from the single-shooting sweep."""
    if n_lift == 0:
        return np.zeros(0), np.zeros(0)
    X = boundary_start(aux, X)
    return X.reshape(-1, order="F"), np.tile(boundary_scales(aux, X), X.shape[1])


def _n_point_rows(g: _GridNLP) -> int:
    return (len(g.clear) + len(g.hard)) * g.rows.size2_out(0)


def _start_clearance(mm: MaxMin, grid: ControlGrid, z) -> float:
    """min_i g_i over the step points of the start (sets the scale of δ in the NLP)."""
    layout = grid.layout(mm.auxiliary())
    fs, J = base_functionals(layout)
    fs.set_objective(J)
    from ..hessian import _interval_inputs

    interval, (V, _) = _interval_points(fs, layout), _interval_inputs(fs)
    data = fs.data_vector()
    Vk = np.asarray(V(z, data))
    y, g = np.concatenate([data[: layout.problem.n], np.zeros(interval.size1_in(0) - layout.problem.n)]), []
    for k in range(layout.grid.p):
        y, gk = interval(y, Vk[:, k])
        g.append(np.asarray(gk).reshape(-1, len(layout.problem.path)))
    return float(np.min(-np.vstack(g)[:, clearance_indices(layout.problem)]))


def _margins(g: _GridNLP, ver, names, eta, tol: float, delta: float) -> bool:
    """Raise η_i by how far the dense grid passes row i's bound (a clearance below δ, a hard
    constraint above 0) where the step points do not; True if any η moved."""
    moved = False
    for i in g.clear + g.hard:
        level = -delta if i in g.clear else 0.0           # the rows: −g_i ≤ −δ, h_l ≤ 0
        beyond = ver.constraints[names[i]].max - level
        if beyond > 0.1 * tol:
            eta[i] += beyond
            moved = True
    return moved


def _targets(g: _GridNLP, aux, z, data, ver, tol: float) -> bool:
    """Shift the terminal targets in ``data`` by the RK grid's defect where verify() misses them."""
    _, xT, _ = g.rows(z, data)
    xT = np.asarray(xT).reshape(-1)
    n, moved = aux.n, False
    for j, name in enumerate(g.fs.target_names):
        error = ver.terminal_errors.get(name, 0.0)
        i = aux.states.index(name)
        d = ver.x_final[i] - xT[i]
        if abs(error) > tol and abs(d) > 0.5 * tol:
            data[n + 1 + j] = aux.terminal[name] - d
            moved = True
    return moved
