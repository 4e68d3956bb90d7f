"""The Evaluator: forward sweep of the time-scaled system and its costate sweep.

The augmented state y = (x, t, Q) obeys, on interval k of s ∈ [0, 1],

    dy/ds = θ_k (f(t, x, σ_k, p), 1, L(t, x, σ_k, p))        (3.13), (5.18)

and is integrated with a fixed number of explicit RK steps per interval, so
steps never straddle a switching time.  The whole sweep is one CasADi SX
graph; its Jacobian by reverse-mode AD is the exact discrete costate
(adjoint) sweep of the step map — the discrete counterpart of the costate
systems of Theorems 3.3, 4.3 and 5.1 — so gradients are exact derivatives of
the computed functionals.  Compiled once per problem structure (cached by a
hash of the traced expressions); every number that may change (x0, T,
targets, strategy numbers w) is an input.
"""

from __future__ import annotations

import hashlib
import logging
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .functionals import FunctionalSet
from .integrate import step, tableau

__all__ = ["Evaluator", "build_count"]

log = logging.getLogger(__name__)
_CACHE: dict[str, "_Compiled"] = {}
_BUILDS = [0]


def build_count() -> int:
    """How many Evaluator structures have been compiled in this process."""
    return _BUILDS[0]


@dataclass
class _Compiled:
    fun: ca.Function        # (z, data, w) -> F
    fun_jac: ca.Function    # (z, data, w) -> (F, dF/dz)
    traj: ca.Function       # (z, data, w) -> (Y, G): states on the step grid, path values
    yN_grad: ca.Function    # (yN, z, data, w) -> dF0/dyN
    step_vjp: ca.Function   # (y, stage controls, θ, p, w, e, lam) -> lam_prev, one step
    stage_controls: ca.Function  # (z, data) -> (U [r × stages·N], θ per step, p, e)
    s_grid: np.ndarray
    build_seconds: float


class Evaluator:
    """Values and exact gradients of every functional of a FunctionalSet.

    Parameters
    ----------
    fs : FunctionalSet with its outputs; ``fs.outputs[0]`` is the objective.
    """

    def __init__(self, fs: FunctionalSet):
        self.fs = fs
        self.layout = fs.layout
        self.problem = fs.layout.problem
        self.data = fs.data_vector()
        self.key = _structure_key(fs)
        cached = _CACHE.get(self.key)
        self.rebuilt = cached is None
        self._c = cached if cached is not None else _compile(fs)
        _CACHE[self.key] = self._c
        self.nfev = 0
        self.njev = 0

    @property
    def build_seconds(self) -> float:
        return self._c.build_seconds if self.rebuilt else 0.0

    @property
    def function(self) -> ca.Function:
        """The compiled functionals F(z, data, w), for backends that differentiate themselves (IPOPT)."""
        return self._c.fun

    @property
    def s_grid(self) -> np.ndarray:
        return self._c.s_grid

    # -- the hot path ---------------------------------------------------------
    def values(self, z, w=()) -> np.ndarray:
        self.nfev += 1
        return np.asarray(self._c.fun(z, self.data, _w(w, self.fs.n_w))).reshape(-1)

    def values_and_jacobian(self, z, w=()) -> tuple[np.ndarray, np.ndarray]:
        self.njev += 1
        F, J = self._c.fun_jac(z, self.data, _w(w, self.fs.n_w))
        return np.asarray(F).reshape(-1), np.asarray(J)

    # -- on request -----------------------------------------------------------
    def trajectory(self, z, w=()) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, x, path values) at every RK step point, columns in time order."""
        Y, G = self._c.traj(z, self.data, _w(w, self.fs.n_w))
        Y, n = np.asarray(Y), self.problem.n
        return Y[n], Y[:n], np.asarray(G)

    def costate(self, z, w=()) -> np.ndarray:
        """Discrete costate λ_j = ∂F0/∂x_j of the objective at every step point, (n × N+1).

        Computed by the explicit backward sweep λ_j = (∂y_{j+1}/∂y_j)ᵀ λ_{j+1},
        λ_N = ∂F0/∂y_N — the adjoint recursion whose continuous limit is the
        costate equation of Theorem 3.3.
        """
        wv = _w(w, self.fs.n_w)
        Y, _ = self._c.traj(z, self.data, wv)
        Y = np.asarray(Y)
        N = Y.shape[1] - 1
        lam = np.asarray(self._c.yN_grad(Y[:, -1], z, self.data, wv)).reshape(-1)
        out = np.empty((Y.shape[0], N + 1))
        out[:, N] = lam
        U, th, params, e = (np.asarray(a) for a in self._c.stage_controls(z, self.data))
        ns = U.shape[1] // N
        for j in range(N - 1, -1, -1):
            us = U[:, j * ns:(j + 1) * ns]
            lam = np.asarray(self._c.step_vjp(Y[:, j], us, th[j], params, wv, e, lam)).reshape(-1)
            out[:, j] = lam
        return out[: self.problem.n]

    def forward_sensitivity(self, z, direction, w=()) -> np.ndarray:
        """dF/dz · v by forward-mode AD (a forward-sensitivity sweep), for checking gradients."""
        fwd = self._c.fun.forward(1)
        wv = _w(w, self.fs.n_w)
        F = self._c.fun(z, self.data, wv)
        out = fwd(z, self.data, wv, F, direction, np.zeros(self.data.size), np.zeros(self.fs.n_w))
        return np.asarray(out).reshape(-1)


def _w(w, n_w: int) -> np.ndarray:
    w = np.asarray(w, dtype=float).reshape(-1)
    if w.size != n_w:
        raise ValueError(f"w: got {w.size} strategy numbers, the functionals take {n_w}.")
    return w


def _point_function(fs: FunctionalSet) -> ca.Function:
    """rhs(t, x, u, p, w, e, θ) = dy/ds = (θ f, θ, θ L_j or L_j): the augmented right-hand side.

    Integrals in t carry the factor θ = dt/ds; integrals in s (Δ of (5.30)) do not.
    """
    th = ca.SX.sym("theta")
    quad = [th * L if m == "t" else L for L, m in zip(fs.integrands, fs.measures)]
    rhs = ca.vertcat(th * fs.dynamics, th, *quad)
    return ca.Function("rhs", [fs.t, fs.x, fs.u, fs.p, fs.w, fs.e, th], [rhs])


def _output_function(fs: FunctionalSet) -> ca.Function:
    outs = ca.vertcat(*[o.expr for o in fs.outputs])
    return ca.Function("out", [fs.T, fs.xT, fs.p, fs.w, fs.e, fs.Q, fs.targets, fs.T_fixed], [outs])


def _path_function(fs: FunctionalSet) -> ca.Function:
    g = ca.vertcat(*fs.path_exprs()) if fs.layout.problem.path else ca.SX(0, 1)
    return ca.Function("path", [fs.t, fs.x, fs.u, fs.p, fs.w, fs.e], [g])


def _structure_key(fs: FunctionalSet) -> str:
    h = hashlib.sha256()
    for f in (_point_function(fs), _output_function(fs), _path_function(fs)):
        h.update(f.serialize().encode())
    h.update(repr((fs.layout.grid.key(), fs.layout.n, fs.n_w, fs.layout.problem.free_T)).encode())
    return h.hexdigest()


def _stage_control(sigma, k: int, frac, linear: bool):
    return sigma[k] + frac * (sigma[k + 1] - sigma[k]) if linear else sigma[k]


def _compile(fs: FunctionalSet) -> _Compiled:
    """Build the sweep graph and its derivatives once."""
    start = time.perf_counter()
    _BUILDS[0] += 1
    lay, pb = fs.layout, fs.layout.problem
    grid, tab = lay.grid, tableau(lay.grid.scheme)
    n, nq = pb.n, len(fs.integrands)
    rhs, out_f, path_f = _point_function(fs), _output_function(fs), _path_function(fs)

    z = ca.SX.sym("z", lay.n)
    data = ca.SX.sym("data", n + 1 + len(fs.target_names))
    w = ca.SX.sym("w", fs.n_w)
    x0, T_fixed, targets = data[:n], data[n], data[n + 1:]
    sigma, theta, params = lay.split(z, T_fixed)
    e = z[lay.slices["extra"]]
    linear = grid.family == "linear"
    p, m = grid.p, grid.steps
    h = 1.0 / (p * m)

    step_f = _step_function(rhs, tab, lay, h)
    y = ca.vertcat(x0, 0, ca.SX.zeros(nq))
    Y, G, U = [y], [], []
    for k in range(p):
        for j in range(m):
            us = ca.horzcat(*[_stage_control(sigma, k, (j + c) / m, linear) for c in tab.c])
            U.append(us)
            G.append(path_f(y[n], y[:n], us[:, 0], params, w, e))
            y = step_f(y, us, theta[k], params, w, e)
            Y.append(y)
    G.append(path_f(y[n], y[:n], _stage_control(sigma, p - 1, 1.0, linear), params, w, e))
    yN = y
    F = out_f(yN[n], yN[:n], params, w, e, yN[n + 1:], targets, T_fixed)
    fun = ca.Function("F", [z, data, w], [F])
    fun_jac = ca.Function("FJ", [z, data, w], [F, ca.jacobian(F, z)])
    traj = ca.Function("traj", [z, data, w], [ca.horzcat(*Y), ca.horzcat(*G)])

    ysym = ca.SX.sym("y", n + 1 + nq)
    F0 = out_f(ysym[n], ysym[:n], params, w, e, ysym[n + 1:], targets, T_fixed)[0]
    yN_grad = ca.Function("dF0", [ysym, z, data, w], [ca.gradient(F0, ysym)])
    step_vjp = _step_vjp(step_f)
    th_steps = ca.vertcat(*[theta[k] for k in range(p) for _ in range(m)])
    stage_controls = ca.Function("stage_controls", [z, data], [ca.horzcat(*U), th_steps, params, e])
    s_grid = np.linspace(0.0, 1.0, p * m + 1)
    seconds = time.perf_counter() - start
    log.info("compiled %s: %d steps, %d functionals, %.3f s", pb.name, p * m, F.numel(), seconds)
    return _Compiled(fun, fun_jac, traj, yN_grad, step_vjp, stage_controls, s_grid, seconds)


def _step_function(rhs, tab, lay, h) -> ca.Function:
    """One RK step of dy/ds = θ (f, 1, L): (y, stage controls [r × stages], θ, p, w, e) -> y_next."""
    pb = lay.problem
    n = pb.n
    ysym = ca.SX.sym("y", rhs.size1_out(0))
    us = ca.SX.sym("us", pb.r, tab.stages)
    th = ca.SX.sym("theta")
    params = ca.SX.sym("p", len(pb.params))
    w = ca.SX.sym("w", rhs.size1_in(4))
    e = ca.SX.sym("e", rhs.size1_in(5))
    f = lambda yy, uu: rhs(yy[n], yy[:n], uu, params, w, e, th)  # noqa: E731
    ynext = step(f, ysym, h, tab, lambda i: (us[:, i],))
    return ca.Function("step", [ysym, us, th, params, w, e], [ynext])


def _step_vjp(step_f: ca.Function) -> ca.Function:
    """λ_prev = (∂step/∂y)ᵀ λ for one step (Evaluator.costate)."""
    args = [ca.SX.sym(f"a{i}", step_f.sparsity_in(i)) for i in range(step_f.n_in())]
    lam = ca.SX.sym("lam", step_f.size1_out(0))
    vjp = ca.jtimes(step_f(*args), args[0], lam, True)
    return ca.Function("step_vjp", [*args, lam], [vjp])
