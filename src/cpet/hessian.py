"""The exact Hessian of the NLP's Lagrangian by the second-order adjoint of the interval map.

The sweep is y_{k+1} = I(y_k, v_k), k = 0..p−1, with v_k = (σ_k, σ_{k+1}, θ_k, params, e)
linear in z (v_k = P_k z + const), y_0 from the data, and the functionals F = Φ(y_p, z).
For the Lagrangian L = σ F0 + Σ λ_i F_i, with the costate μ_p = ∇_y (σ Φ0 + λ·Φ)(y_p),
μ_k = (∂I/∂y_k)ᵀ μ_{k+1} (the reverse sweep of ``cpet.evaluate``) and the forward
sensitivities S_k = dy_k/dz, S_0 = 0, S_{k+1} = (∂I/∂y) S_k + (∂I/∂v) P_k,

    ∇²L = Σ_k W_kᵀ ∇²_{(y,v)} (μ_{k+1}·I)(y_k, v_k) W_k + W_pᵀ ∇²_{(y,z)} L_Φ(y_p, z) W_p,

with W_k = (S_k; P_k) and W_p = (S_p; 1): the discrete counterpart of the second-order
adjoint (forward-over-reverse) of the costate systems of Theorems 3.3 and 5.1.  Every
per-interval piece is one small SX function of a single interval (m RK steps), mapped over
the p intervals, so the Hessian builds in milliseconds and costs about p·n_z² per call, where
differentiating the fully inlined sweep twice builds a graph hundreds of times the sweep's.

Pointwise constraints (``FunctionalSet.add_pointwise``) at the stage points of interval k are
functions G_k(y_k, v_k) of the same interval; with their multipliers λ_k they enter as stage
terms: μ_k = (∂I/∂y_k)ᵀ μ_{k+1} + ∇_y (λ_k·G_k), and the interval's Hessian is that of
μ_{k+1}·I + λ_k·G_k.  Their value at T belongs to the end term L_Φ.

Nodewise rows (``FunctionalSet.add_nodewise``) are functions of z alone and join the end term.

Interior-point (waypoint) constraints read intermediate y_k; their layouts get no
``lagrangian_hessian`` (None), nor do inputs v_k not linear in z; the caller then
differentiates the inlined graph instead.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .evaluate import (_interval_function, _output_function, _point_function, _pointwise_function, _step_function,
                       nodewise_rows)
from .functionals import FunctionalSet
from .integrate import tableau

__all__ = ["lagrangian_hessian"]


def lagrangian_hessian(fs: FunctionalSet) -> ca.Function | None:
    """H(z, data, w, σ, λ) = ∇²_z (σ F0 + λ·F_{1:}) (dense n_z × n_z), or None for waypoint layouts."""
    lay, pb = fs.layout, fs.layout.problem
    if lay.waypoint_k:
        return None
    grid, tab = lay.grid, tableau(lay.grid.scheme)
    n, nq, p = pb.n, len(fs.integrands), grid.p
    ny, nz, nw = n + 1 + nq, lay.n, fs.n_w
    pw_f = _pointwise_function(fs)
    interval = _interval_function(_step_function(_point_function(fs), tab, lay, 1.0 / (p * grid.steps), pw_f),
                                  tab, pb.r, grid.steps, grid.family)
    inputs = _interval_inputs(fs)
    if inputs is None:
        return None
    V, P = inputs
    nv = V.size1_out(0)
    npk = interval.size1_out(1) if pw_f is not None else 0           # pointwise rows per interval
    local = _local_functions(interval, pb.r, len(pb.params), lay.slices["extra"].stop - lay.slices["extra"].start,
                             ny, nv, nz, nw)
    phi = _terminal_hessian(fs, ny)

    z, data, w = ca.MX.sym("z", nz), ca.MX.sym("data", fs.n_data), ca.MX.sym("w", nw)
    n_out = len(fs.outputs) - 1
    n_nodes = fs.node_count * len(fs.nodewise)
    sigma, lam = ca.MX.sym("sigma"), ca.MX.sym("lam", n_out + npk * p + (len(fs.pointwise) if npk else 0) + n_nodes)
    if npk:
        # the outputs, the pointwise rows at T and the nodewise rows: the end term's multipliers
        lam_end = ca.vertcat(lam[:n_out], lam[n_out + npk * p:])
        Lk = ca.reshape(lam[n_out:n_out + npk * p], npk, p)           # λ_k of the stage points, npk × p
    else:
        lam_end, Lk = lam, ca.MX(0, p)
    Vk = V(z, data)                                                   # nv × p
    y0 = ca.vertcat(data[:n], 0, ca.MX.zeros(nq))
    Pk = ca.DM(P)                                                     # nv × (nz·p)
    Ys, Ss = local["fwd"].mapaccum("fwd_sweep", p, 2)(y0, ca.MX.zeros(ny, nz), Vk, Pk, ca.repmat(w, 1, p))
    Y = ca.horzcat(y0, Ys)                                            # y_0 .. y_p
    S = ca.horzcat(ca.MX.zeros(ny, nz), Ss)                           # S_0 .. S_p (ny × nz blocks)
    yp, Sp = Y[:, p], S[:, p * nz:]
    mu_p, Hphi = phi(yp, z, data, w, sigma, lam_end)
    rev = list(range(p - 1, 0, -1))                                   # μ_k for k = p−1 .. 1
    if rev:
        mus = local["back"].mapaccum("back_sweep", len(rev))(mu_p, Y[:, rev], Vk[:, rev], ca.repmat(w, 1, len(rev)),
                                                             Lk[:, rev])
        M = ca.horzcat(mus[:, ::-1], mu_p)                            # μ_1 .. μ_p
    else:
        M = mu_p
    Hsum = local["loc"].map("loc_sum", "serial", p, [5], [0])(Y[:, :p], Vk, M, S[:, :p * nz], Pk, w, Lk)
    Wp = ca.vertcat(Sp, ca.MX.eye(nz))
    H = Hsum + ca.mtimes([Wp.T, Hphi, Wp])
    return ca.Function("lagrangian_hessian", [z, data, w, sigma, lam], [H])


def _interval_inputs(fs: FunctionalSet) -> tuple[ca.Function, np.ndarray] | None:
    """V(z, data): the columns v_k = (σ_k, σ_{k+1}, θ_k, params, e), and P = [P_0 … P_{p−1}] = ∂v_k/∂z
    (None if v_k is not linear in z with constant slopes)."""
    lay = fs.layout
    n, p, fam = lay.problem.n, lay.grid.p, lay.grid.family
    z, data = ca.SX.sym("z", lay.n), ca.SX.sym("data", fs.n_data)
    sigma, theta, params = lay.split(z, data[n])
    e = z[lay.slices["extra"]]
    # vec: an empty slice of a 1 × 1 z is 1 × 0 (no control, or p = 1 without parameters), which vertcat
    # stacks as a structural zero row instead of nothing
    cols = [ca.vertcat(*(ca.vec(x) for x in (sigma[k], sigma[fam.right_index(k)], theta[k], params, e))) for k in range(p)]
    V = ca.horzcat(*cols)
    J = ca.jacobian(ca.vec(V), z)
    if ca.depends_on(J, ca.vertcat(z, data)):       # θ_k nonlinear in z or data-dependent slopes
        return None
    Jn = np.asarray(ca.Function("J", [], [J])()["o0"]) if J.nnz() else np.zeros(J.shape)
    nv = cols[0].numel()
    P = np.hstack([Jn[k * nv:(k + 1) * nv, :] for k in range(p)])
    return ca.Function("V", [z, data], [V]), P


def _local_functions(interval, r, npar, ne, ny, nv, nz, nw) -> dict:
    """The per-interval pieces: forward (y, S) step, costate step, and W_kᵀ ∇²(μ·I + λ_k·G_k) W_k
    (λ_k·G_k: the interval's pointwise rows, none without them)."""
    y, v, w, mu = ca.SX.sym("y", ny), ca.SX.sym("v", nv), ca.SX.sym("w", nw), ca.SX.sym("mu", ny)
    sk, sk1, th = v[:r], v[r:2 * r], v[2 * r]
    params, e = v[2 * r + 1:2 * r + 1 + npar], v[2 * r + 1 + npar:]
    out = interval(y, sk, sk1, th, params, w, e)
    yn, G = (out, ca.SX(0, 1)) if interval.n_out() == 1 else out
    lk = ca.SX.sym("lam_k", G.numel())
    stage = ca.dot(lk, G) if G.numel() else ca.SX(0)
    A, B = ca.jacobian(yn, y), ca.jacobian(yn, v)
    Hloc = ca.hessian(ca.dot(mu, yn) + stage, ca.vertcat(y, v))[0]
    fwd_y, fwd_S = ca.SX.sym("Sy", ny, nz), ca.SX.sym("P", nv, nz)
    fwd = ca.Function("fwd", [y, fwd_y, v, fwd_S, w], [yn, ca.mtimes(A, fwd_y) + ca.mtimes(B, fwd_S)])
    back = ca.Function("back", [mu, y, v, w, lk], [ca.mtimes(A.T, mu) + ca.gradient(stage, y)])
    hloc = ca.Function("hloc", [y, v, mu, w, lk], [Hloc])
    # W_kᵀ Hloc W_k in MX: the nz × nz products stay dense matrix products, not SX scalars
    ym, vm, mum, wm = ca.MX.sym("y", ny), ca.MX.sym("v", nv), ca.MX.sym("mu", ny), ca.MX.sym("w", nw)
    Sm, Pm, lkm = ca.MX.sym("S", ny, nz), ca.MX.sym("P", nv, nz), ca.MX.sym("lam_k", G.numel())
    W = ca.vertcat(Sm, Pm)
    loc = ca.Function("loc", [ym, vm, mum, Sm, Pm, wm, lkm], [ca.mtimes([W.T, hloc(ym, vm, mum, wm, lkm), W])])
    return {"fwd": fwd, "back": back, "loc": loc}


def _terminal_hessian(fs: FunctionalSet, ny: int) -> ca.Function:
    """(y_p, z, data, w, σ, λ) -> (∇_y L_Φ, ∇²_{(y,z)} L_Φ) of L_Φ = σ Φ0 + λ·Φ_{1:} at the sweep's end
    (Φ_{1:}: the outputs, then the pointwise rows at T with the control at T, then the nodewise
    rows, functions of z alone)."""
    lay = fs.layout
    n, p, fam = lay.problem.n, lay.grid.p, lay.grid.family
    yp, z, data, w = ca.SX.sym("y", ny), ca.SX.sym("z", lay.n), ca.SX.sym("data", fs.n_data), ca.SX.sym("w", fs.n_w)
    sigma = ca.SX.sym("sigma")
    lam = ca.SX.sym("lam", len(fs.outputs) - 1 + len(fs.pointwise) + fs.node_count * len(fs.nodewise))
    sig, _, params = lay.split(z, data[n])
    e = z[lay.slices["extra"]]
    F = _output_function(fs)(yp[n], yp[:n], params, w, e, yp[n + 1:], data[n + 1:], data[n],
                             ca.SX(0, 1), ca.SX(n, 0))
    pw_f = _pointwise_function(fs)
    if pw_f is not None:
        F = ca.vertcat(F, pw_f(yp[n], yp[:n], fam.stage(sig[p - 1], sig[fam.right_index(p - 1)], 1.0), params, w, e))
    F = ca.vertcat(F, nodewise_rows(fs, z, w))
    L = sigma * F[0] + (ca.dot(lam, F[1:]) if F.numel() > 1 else 0)
    H = ca.hessian(L, ca.vertcat(yp, z))[0]
    return ca.Function("phi", [yp, z, data, w, sigma, lam], [ca.gradient(L, yp), H])
