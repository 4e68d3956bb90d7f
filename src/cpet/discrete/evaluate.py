"""The discrete Evaluator: forward recursion and delayed costate recursion, Theorem 2.3.

Forward (2.1): the state and its delay line travel as one carry
ξ(k) = (x(k), x(k−1), ..., x(k−H), Q(k)), H the largest state delay and Q the
running sums of every L_i, through one SX step function repeated M times
(``casadi.Function.mapaccum``, so the graph does not grow with M and neither
does the build time).

Backward (2.31)-(2.38), with several delays.  For state delays h_1..h_p and
control delays e_1..e_q (one of each, hx and hu, in the thesis) the Hamiltonian
(2.31) picks up one shifted term per delayed argument:

    H_i(k) = L_i(k) + λ_i(k+1)ᵀ f(k)
             + Σ_j [L_i(k+h_j) + λ_i(k+h_j+1)ᵀ f(k+h_j)] e(M−k−h_j−1)      (state delays)

(the control delays add the analogous terms for ∂/∂u(k)).  Splitting the
unshifted part H°_i(k) = L_i(k) + λ_i(k+1)ᵀ f(k) by its arguments,

    a_k = ∂H°(k)/∂x(k),     b_k^j = ∂H°(k)/∂x(k−h_j),
    c_k = ∂H°(k)/∂u(k),     d_k^j = ∂H°(k)/∂u(k−e_j),

the costate (2.34)-(2.35) and the gradient (2.38) are

    λ(M) = ∂Φ/∂x(M),     λ(k) = a_k + Σ_j b^j_{k+h_j},                      (2.34), (2.35a)
    ∂g/∂u(k) = c_k + Σ_j d^j_{k+e_j},                                        (2.38)

with b^j_l = d^j_l = 0 for l ≥ M (the Heaviside factors e(M−k−h) of (2.31),
and (2.35b)-(2.37): nothing beyond the horizon).  One delay (p = q = 1) is
exactly the recursion of the thesis.  The carry of the backward recursion holds
λ(k+1) and H accumulators A_1..A_H, A_m = Σ of the b^j_l already computed that
belong to λ(k+m−1): at step k, λ(k) = a_k + A_1 (+ b_k^j for a delay 0, the
one-delay form hx = 0), and A'_m = A_{m+1} + Σ_{j: h_j = m} b_k^j.  All
functionals (cost and constraints) get their costates in one backward pass;
the control gradient adds the shifted d^j after the pass.

A strategy's own decision variables e (the ε of the exact penalty, appended
to z) do not enter the dynamics, so ∂g/∂e = ∂Φ/∂e + Σ_k ∂L(k)/∂e, the
discrete form of (5.39), summed in the same pass.  The same step function's
reverse-mode AD is the reference the tests compare against (``jacobian_ad``,
``costate_ad``).
"""

from __future__ import annotations

import hashlib
import logging
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..buffered import BufferedFunction
from .functionals import DiscreteFunctionals

__all__ = ["DiscreteEvaluator", "data_vector"]

log = logging.getLogger(__name__)
_CACHE: dict[str, "_Compiled"] = {}


@dataclass
class _Compiled:
    fun: ca.Function     # (z, data, w) -> F
    sweep: ca.Function   # (z, data, w) -> (F, J, Λ, X)
    fwd_delta: ca.Function  # (z, data, w, Δ) -> F, states perturbed by Δ (for costate_ad)
    build_seconds: float


def data_vector(problem) -> np.ndarray:
    """The numbers a solve may change without a rebuild: x0, φ rows (k = −H..−1), γ rows (k = −E..−1)."""
    return np.concatenate([problem.x0, problem.phi.ravel(), problem.gamma.ravel()]).astype(float)


class DiscreteEvaluator:
    """Values, exact gradients and costates of every functional of a DiscreteFunctionals.

    Parameters
    ----------
    fs : the functionals; ``fs.items[0]`` is the objective.

    Duck-types the interface of the NLP backends (``values``,
    ``values_and_jacobian``, ``nfev``, ``njev``, ``key``, ``data``, ``function``).
    """

    def __init__(self, fs: DiscreteFunctionals):
        self.fs = fs
        self.problem = fs.problem
        self.data = data_vector(fs.problem)
        self.key = _structure_key(fs)
        cached = _CACHE.get(self.key)
        self.rebuilt = cached is None
        self._c = cached if cached is not None else _compile(fs)
        _CACHE[self.key] = self._c
        self.nfev = 0
        self.njev = 0
        self._ad = None
        self._values = BufferedFunction(self._c.fun, flat=(0,))
        self._values_and_jacobian = BufferedFunction(self._c.sweep, flat=(0,))

    @property
    def build_seconds(self) -> float:
        return self._c.build_seconds if self.rebuilt else 0.0

    @property
    def function(self) -> ca.Function:
        """F(z, data, w), for backends that differentiate themselves (IPOPT)."""
        return self._c.fun

    # -- the hot path -----------------------------------------------------------
    def values(self, z, w=(), data=None) -> np.ndarray:
        """Every NLP function (the functionals g_i(u), (2.13)-(2.15), or the outputs composed of them),
        from the forward recursion only; z = (u(0), ..., u(M−1), e)."""
        self.nfev += 1
        return self._values(z, self._data(data), self._w(w))[0]

    def values_and_jacobian(self, z, w=(), data=None) -> tuple[np.ndarray, np.ndarray]:
        """(F, dF/dz): the values and the gradients (2.38) of every functional in one call."""
        self.njev += 1
        F, J, _, _ = self._values_and_jacobian(z, self._data(data), self._w(w))
        return F, J

    # -- on request -------------------------------------------------------------
    def trajectory(self, z, w=(), data=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(k, x, step values): the steps 0..M, the states of the forward recursion (2.1), (n × M+1),
        and no path values (the all-time-step constraints are checked by ``check``)."""
        X = np.asarray(self._c.sweep(z, self._data(data), self._w(w))[3])
        return np.arange(X.shape[1], dtype=float), X, np.zeros((0, X.shape[1]))

    def _data(self, data) -> np.ndarray:
        return self.data if data is None else np.asarray(data, dtype=float)

    def costate(self, z, w=()) -> np.ndarray:
        """λ_i(k), k = 0..M, of every canonical functional by the delayed recursion (2.34)-(2.37): (nF, n, M+1)."""
        lam = np.asarray(self._c.sweep(z, self.data, self._w(w))[2])
        n, nF = self.problem.n, len(self.fs.items)
        return lam.reshape(nF, n, -1)

    def jacobian_ad(self, z, w=()) -> np.ndarray:
        """dF/dz (the NLP's functions) by CasADi's AD of the forward recursion (the reference for tests)."""
        return self._ad_function()(z, self.data, self._w(w), 0.0)[0].full()

    def costate_ad(self, z, w=()) -> np.ndarray:
        """∂g_i/∂x(k) of the canonical functionals by AD: the derivative with respect to a perturbation
        added to x(k), (nF, n, M+1)."""
        J = self._ad_function()(z, self.data, self._w(w), 0.0)[1].full()
        n, nF = self.problem.n, len(self.fs.items)
        return J.reshape(nF, self.problem.M + 1, n).transpose(0, 2, 1)

    def _ad_function(self) -> ca.Function:
        if self._ad is None:
            f = self._c.fwd_delta
            z, data, w = (ca.MX.sym(nm, f.sparsity_in(i)) for i, nm in enumerate(("z", "data", "w")))
            D = ca.MX.sym("D", f.sparsity_in(3))
            F, Fraw = f(z, data, w, D)
            self._ad = ca.Function("ad", [z, data, w, D], [ca.jacobian(F, z), ca.jacobian(Fraw, D)])
        return self._ad

    def _w(self, w) -> np.ndarray:
        w = np.asarray(w, dtype=float).reshape(-1)
        if w.size != self.fs.n_w:
            raise ValueError(f"w: got {w.size} strategy numbers, the functionals take {self.fs.n_w}.")
        return w


def _structure_key(fs: DiscreteFunctionals) -> str:
    h = hashlib.sha256()
    for f in (fs.running_function(), fs.terminal_function()):
        h.update(f.serialize().encode())
    out = fs.output_function()
    if out is not None:
        h.update(out.serialize().encode())
    pb = fs.problem
    h.update(repr((pb.M, pb.x_delays, pb.u_delays, pb.n, pb.r, len(fs.items), fs.n_w, fs.n_e)).encode())
    return h.hexdigest()


def _forward_step(stepf: ca.Function, n: int, xdel: tuple, nF: int, nw: int, ne: int) -> ca.Function:
    """ξ(k+1) from ξ(k) = (x(k), ..., x(k−H), Q): (ξ, k, u, ud, δ, w, e) -> ξ(k+1), (2.1a)."""
    r, H = stepf.size1_in(3), max(xdel, default=0)
    carry = ca.SX.sym("xi", n * (H + 1) + nF)
    k, u, ud = ca.SX.sym("k"), ca.SX.sym("u", r), ca.SX.sym("ud", stepf.size1_in(4))
    delta, w, e = ca.SX.sym("delta", n), ca.SX.sym("w", nw), ca.SX.sym("e", ne)
    x, Q = carry[:n], carry[n * (H + 1):]
    xd = ca.vertcat(*[carry[n * h:n * (h + 1)] for h in xdel]) if xdel else ca.SX(0, 1)
    fx, L = stepf(k, x, xd, u, ud, w, e)
    nxt = ca.vertcat(fx + delta, carry[: n * H], Q + L)
    return ca.Function("fwd_step", [carry, k, u, ud, delta, w, e], [nxt])


def _backward_step(stepf: ca.Function, n: int, xdel: tuple, udel: tuple, nF: int, nw: int, ne: int) -> ca.Function:
    """One step of the delayed costate recursion (2.34): (η, k, x, xd, u, ud, w, e) -> (η', c_k, d_k, ∂L/∂e).

    η = (λ(k+1), A_1, ..., A_H) for all functionals, A_m the delayed contributions already
    computed for λ(k+m−1); η' = (λ(k), A'_1, ..., A'_H).  ``d_k`` stacks d_k^1..d_k^q.
    """
    r, m, H = stepf.size1_in(3), n * nF, max(xdel, default=0)
    p, q = len(xdel), len(udel)
    carry = ca.SX.sym("eta", m * (H + 1))
    k, x, xd = ca.SX.sym("k"), ca.SX.sym("x", n), ca.SX.sym("xd", n * p)
    u, ud, w, e = ca.SX.sym("u", r), ca.SX.sym("ud", r * q), ca.SX.sym("w", nw), ca.SX.sym("e", ne)
    lam_next = ca.reshape(carry[:m], n, nF)
    fx, L = stepf(k, x, xd, u, ud, w, e)
    Hk = L + ca.mtimes(lam_next.T, fx)                     # H°_i: H_i of (2.31) without the delayed shifts
    a, c = ca.jacobian(Hk, x).T, ca.jacobian(Hk, u).T      # n × nF, r × nF
    b = [ca.jacobian(Hk, xd[j * n:(j + 1) * n]).T for j in range(p)]     # b_k^j, n × nF
    d = [ca.jacobian(Hk, ud[j * r:(j + 1) * r]).T for j in range(q)]     # d_k^j, r × nF
    acc = [ca.reshape(carry[m * i:m * (i + 1)], n, nF) for i in range(1, H + 1)]   # A_1..A_H
    lam = a + (acc[0] if H else 0)
    for j, h in enumerate(xdel):
        if h == 0:                                          # the one-delay form hx = 0: xd is x(k) itself
            lam = lam + b[j]
    new_acc = []
    for i in range(1, H + 1):                               # A'_i = A_{i+1} + Σ_{j: h_j = i} b_k^j
        A = acc[i] if i < H else ca.SX.zeros(n, nF)
        for j, h in enumerate(xdel):
            if h == i:
                A = A + b[j]
        new_acc.append(ca.vec(A))
    nxt = ca.vertcat(ca.vec(lam), *new_acc)
    dcol = ca.vertcat(*[ca.vec(dj) for dj in d]) if d else ca.SX(0, 1)
    de = ca.vec(ca.jacobian(L, e))                          # ∂L_i/∂e, nF × ne stacked by columns
    return ca.Function("bwd_step", [carry, k, x, xd, u, ud, w, e], [nxt, ca.vec(c), dcol, de])


def _shift_left(A, h: int):
    """Columns j ↦ A[:, j+h], zero past the end (the factor e(M−k−h) of (2.31))."""
    if h == 0:
        return A
    return ca.horzcat(A[:, h:], ca.MX.zeros(A.shape[0], h))


def _delayed_columns(hist, X, delays: tuple, M: int):
    """x(k − h) for k = 0..M−1 stacked over the delays: rows (x(k−h_1); ...; x(k−h_p)), M columns.

    ``hist`` holds k = −H..−1 (column j is k = −H + j), ``X`` holds k = 0, 1, ...
    """
    H = hist.shape[1]
    if not delays:
        return ca.MX(0, M)
    ext = ca.horzcat(hist, X) if H else X
    return ca.vertcat(*[ext[:, H - h:H - h + M] for h in delays])


def _compile(fs: DiscreteFunctionals) -> _Compiled:
    """Build the forward and backward recursions once per problem structure."""
    start = time.perf_counter()
    pb = fs.problem
    n, r, M, nF, nw, ne = pb.n, pb.r, pb.M, len(fs.items), fs.n_w, fs.n_e
    xdel, udel, H, E = pb.x_delays, pb.u_delays, pb.x_history, pb.u_history
    stepf, Phi = fs.running_function(), fs.terminal_function()
    dPhi = ca.Function("dPhi", [fs.xM, fs.w, fs.e], [ca.jacobian(Phi(fs.xM, fs.w, fs.e), fs.xM).T,
                                                     ca.jacobian(Phi(fs.xM, fs.w, fs.e), fs.e)])  # (2.35a)
    fwd = _forward_step(stepf, n, xdel, nF, nw, ne).mapaccum("forward", M)
    bwd = _backward_step(stepf, n, xdel, udel, nF, nw, ne).mapaccum("costate", M)
    outf = fs.output_function()

    z, data, w = ca.MX.sym("z", r * M + ne), ca.MX.sym("data", n * (1 + H) + r * E), ca.MX.sym("w", nw)
    D = ca.MX.sym("D", n, M + 1)
    x0 = data[:n]
    hist = ca.reshape(data[n:n * (1 + H)], n, H)            # column j: φ(−H + j)
    gam = ca.reshape(data[n * (1 + H):], r, E)               # column j: γ(−E + j)
    U = ca.reshape(z[: r * M], r, M)
    e = z[r * M:]
    Ud = _delayed_columns(gam, U, udel, M)                   # u(k − e_j), stacked over j
    K = ca.DM(np.arange(M, dtype=float)).T
    W, Em = ca.repmat(w, 1, M), ca.repmat(e, 1, M)

    def forward(Dm):
        first = x0 + Dm[:, 0]
        carry0 = ca.vertcat(first, *[hist[:, H - 1 - j] for j in range(H)], ca.MX.zeros(nF))
        C = fwd(carry0, K, U, Ud, Dm[:, 1:], W, Em)
        X = ca.horzcat(first, C[:n, :])
        return Phi(X[:, M], w, e) + C[n * (H + 1):, M - 1], X

    def composed(Fraw):
        return Fraw if outf is None else outf(Fraw, w, e)[0]

    F_d, _ = forward(D)
    Fraw, X = forward(ca.MX.zeros(n, M + 1))
    Xd = _delayed_columns(hist, X, xdel, M)                  # x(k − h_j), k = 0..M−1
    rev = list(range(M - 1, -1, -1))
    lamM, dPhi_e = dPhi(X[:, M], w, e)
    carry0 = ca.vertcat(ca.vec(lamM), ca.MX.zeros(n * nF * H))
    Cb, Cc, Cd, Ce = bwd(carry0, K[:, rev], X[:, rev], Xd[:, rev], U[:, rev], Ud[:, rev], W[:, rev], Em[:, rev])
    Lam = ca.horzcat(Cb[: n * nF, rev], ca.vec(lamM))        # λ_i(k), k = 0..M; rows i·n + j
    G = Cc[:, rev]                                           # (2.38): rows i·r + j, columns k
    for j, eh in enumerate(udel):
        G = G + _shift_left(Cd[j * r * nF:(j + 1) * r * nF, rev], eh)
    Ju = ca.vertcat(*[ca.reshape(G[i * r:(i + 1) * r, :], 1, r * M) for i in range(nF)])
    Je = ca.reshape(ca.sum2(Ce), nF, ne) + dPhi_e if ne else ca.MX(nF, 0)
    Jraw = ca.horzcat(Ju, Je)
    if outf is None:
        F, J = Fraw, Jraw
    else:                                                    # chain rule through the composed outputs
        F, dFdg, dFde = outf(Fraw, w, e)
        J = ca.mtimes(dFdg, Jraw) + ca.horzcat(ca.MX(F.shape[0], r * M), dFde)
    fun = ca.Function("F", [z, data, w], [F])
    sweep = ca.Function("sweep", [z, data, w], [F, J, Lam, X])
    fwd_delta = ca.Function("F_delta", [z, data, w, D], [composed(F_d), F_d])
    seconds = time.perf_counter() - start
    log.info("compiled %s: M = %d, n = %d, %d functionals, %.3f s", pb.name, M, n, nF, seconds)
    return _Compiled(fun, sweep, fwd_delta, seconds)
