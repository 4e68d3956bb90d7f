"""Independent CasADi + IPOPT check of the abort-landing maxmin problem (Boeing 727, windshear).

The model is written here again, from ``reference/problems.md`` (Chapter 3, abort
landing of a Boeing 727 in a windshear downburst), as plain CasADi SX expressions —
nothing is imported from ``cpet``.  The question it answers: which branch of the
downdraft B(x) on 4100 ≤ x ≤ 4600 gives the independent collocation numbers quoted
in problems.md (491.13 ft at N = 200, 491.92 ft at N = 400), and what the
collocation optimum is for the other branch.

* ``--downdraft as-printed``: B = d (4600 − x)³ − e (4600 − x)⁴ (thesis, problems.md);
  B jumps from −6.11 to −13.96 at x = 4100.
* ``--downdraft continuous``: B = d (4600 − x)³ + e (4600 − x)⁴ (Miele 1987, Bulirsch
  et al. 1991, ICLOCS2), C¹ with the bell −51 exp(−c (x − 2300)⁴) at x = 4100.

Everything else is identical.  dB/dx in Ẇh is the branchwise derivative (no impulse
at a jump).  Two control models (problems.md, **(choice)**), ``--model``:

* ``alpha`` (default; the thesis model): α is the control, −10° ≤ α ≤ αmax = 17.2°.
* ``rate`` (Bulirsch, Montrone & Pesch 1991): α is a fifth state, α(0) = α0 = 7.353°,
  driven by the control u = α̇, |α̇| ≤ 3°/s; path constraint α ≤ αmax at every node and
  midpoint (no lower bound on α).  u is scaled by 3°/s inside the NLP.

Transcription: Hermite–Simpson, separated form, N equal intervals on [0, 40] s;
node and midpoint states and controls are variables (the control is the HS quadratic
through u_k, u_m, u_k+1).  Epigraph: maximize δ s.t. h ≥ δ at every node and
midpoint, γ(40) = 7.431°.  The whole NLP in SX, IPOPT with the exact Hessian, tol
1e-8, MUMPS.  Several starts (``--starts`` a in degrees; α model: constant α = a;
rate model: α ramps from α0 to a at 3°/s and then stays, u = ±3°/s then 0; states
from simulating that control); the best successful solve is kept.

After IPOPT the control is re-simulated with scipy ``solve_ivp`` DOP853 (rtol 1e-10,
atol 1e-12), interval by interval (and split at the thrust kink t0), sampled on a
dense grid (``--dense`` points per interval); min h, its time, the γ(tf) error and
max(α − αmax) on the dense grid are reported, for both the HS-quadratic and the
piecewise-linear control interpolation (rate model: the 5-state system, α integrated
from u; α model: α is the interpolated control itself).  In the rate model only the
quadratic re-simulation is consistent with the transcription: HS integrates α̇ = u with
Simpson's weights, exact for the quadratic, and on the α = αmax arc u is undetermined
up to a node/midpoint pattern (u_k = u_k+1 = c, u_m = −c/2) that Simpson's rule
cancels.  Under the linear interpolant that pattern no longer integrates to zero, so
α drifts and the linear rows are no measure of the optimum.  The quadratic interpolant
can also leave |α̇| ≤ 3°/s between nodes and midpoints (``max_abs_u_degps``).

    python benchmarks/abort_landing_collocation.py --N 200 400 800 \\
        --downdraft as-printed continuous --json benchmarks/results/abort_landing_collocation.json
    python benchmarks/abort_landing_collocation.py --model rate --N 200 400 800 \\
        --downdraft as-printed continuous --json benchmarks/results/abort_landing_collocation_rate.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from machine import machine_info  # noqa: E402  (benchmarks/machine.py, not cpet)

DEG = math.pi / 180.0

# Table 3.1
RHO = 0.2203e-2
S = 0.1560e4
G = 32.171
MG = 150000.0
M = MG / G
DELTA_T = 2.0 * DEG          # thrust inclination
A0, A1, A2 = 0.4456e5, -0.2398e2, 0.1442e-1
BETA0, BETADOT0 = 0.3825, 0.2
T0_BETA = (1.0 - BETA0) / BETADOT0
B0, B1, B2 = 0.1551, 0.12369, 2.4203
C0, C1, C2 = 0.7125, 6.0877, -9.0277
ALPHA_STAR = 12.0 * DEG
ALPHA_MAX = 17.2 * DEG
ALPHA_MIN = -10.0 * DEG
TF = 40.0
K_WIND = 1.0
H_STAR = 1000.0
WA, WB = 6e-8, -4e-11
WC = -math.log(25.0 / 30.6) * 1e-12
WD, WE = -8.02881e-8, 6.28083e-11
X0 = np.array([0.0, 600.0, 239.7, -2.249 * DEG])
ALPHA0 = 7.353 * DEG
GAMMA_F = 7.431 * DEG

# variable scaling: x/1000 ft, h/100 ft, V/100 ft/s, γ rad; δ/100 ft
XSCALE = np.array([1000.0, 100.0, 100.0, 1.0])
DSCALE = 100.0

# rate model: α the fifth state (rad, scale 1), control u = α̇ (rad/s), |u| ≤ 3°/s
RATE_MAX = 3.0 * DEG
MODELS = ("alpha", "rate")
MODEL_TEXT = {"alpha": "alpha model (alpha the control, -10 <= alpha <= 17.2 deg)",
              "rate": ("rate model (alpha a state, alpha(0) = 7.353 deg, control alpha-dot, |alpha-dot| <= 3 deg/s, "
                       "alpha <= 17.2 deg at every node and midpoint)")}


def model_data(model: str) -> dict:
    """Per-model dimensions, initial state, state scaling, control bounds and control scaling."""
    if model == "alpha":
        return {"nx": 4, "x0": X0, "xscale": XSCALE, "ulo": ALPHA_MIN, "uhi": ALPHA_MAX, "uscale": 1.0}
    if model == "rate":
        return {"nx": 5, "x0": np.r_[X0, ALPHA0], "xscale": np.r_[XSCALE, 1.0],
                "ulo": -RATE_MAX, "uhi": RATE_MAX, "uscale": RATE_MAX}
    raise ValueError(model)


def wind_A(x):
    """A(x), four branches (problems.md)."""
    return ca.if_else(
        x <= 500, -50 + WA * x**3 + WB * x**4,
        ca.if_else(
            x <= 4100, (x - 2300) / 40,
            ca.if_else(x <= 4600, 50 - WA * (4600 - x) ** 3 - WB * (4600 - x) ** 4, 50)))


def wind_B(x, downdraft: str):
    """B(x), four branches; the 4100–4600 branch per ``downdraft``."""
    if downdraft == "as-printed":
        third = WD * (4600 - x) ** 3 - WE * (4600 - x) ** 4
    elif downdraft == "continuous":
        third = WD * (4600 - x) ** 3 + WE * (4600 - x) ** 4
    else:
        raise ValueError(downdraft)
    return ca.if_else(
        x <= 500, WD * x**3 + WE * x**4,
        ca.if_else(
            x <= 4100, -51 * ca.exp(-WC * (x - 2300) ** 4),
            ca.if_else(x <= 4600, third, 0)))


def rhs_expr(t, X, alpha, downdraft: str, k: float = K_WIND):
    """ẋ, ḣ, V̇, γ̇ (problems.md), SX; angles in radians; windshear intensity k (Wx = k A, Wh = k (h/h*) B)."""
    x, h, V, gam = X[0], X[1], X[2], X[3]
    beta = ca.if_else(t <= T0_BETA, BETA0 + BETADOT0 * t, 1.0)
    thrust = beta * (A0 + A1 * V + A2 * V**2)
    CD = B0 + B1 * alpha + B2 * alpha**2
    CL = ca.if_else(alpha <= ALPHA_STAR, C0 + C1 * alpha,
                    C0 + C1 * alpha + C2 * (alpha - ALPHA_STAR) ** 2)
    q = 0.5 * RHO * S * V**2
    drag, lift = q * CD, q * CL
    xs = ca.SX.sym("xs")
    Ax, Bx = wind_A(xs), wind_B(xs, downdraft)
    # branchwise derivatives: d/dx of an if_else in SX is the if_else of the branch derivatives
    dA = ca.Function("dA", [xs], [ca.jacobian(Ax, xs)])(x)
    dB = ca.Function("dB", [xs], [ca.jacobian(Bx, xs)])(x)
    A = ca.Function("A", [xs], [Ax])(x)
    B = ca.Function("B", [xs], [Bx])(x)
    Wx = k * A
    Wh = k * (h / H_STAR) * B
    xdot = V * ca.cos(gam) + Wx
    hdot = V * ca.sin(gam) + Wh
    Wxdot = k * dA * xdot
    Whdot = k * (h / H_STAR) * dB * xdot + k * B / H_STAR * hdot
    Vdot = (thrust / M) * ca.cos(alpha + DELTA_T) - drag / M - G * ca.sin(gam) - (Wxdot * ca.cos(gam) + Whdot * ca.sin(gam))
    gdot = ((thrust / (M * V)) * ca.sin(alpha + DELTA_T) + lift / (M * V) - (G / V) * ca.cos(gam)
            + (1 / V) * (Wxdot * ca.sin(gam) - Whdot * ca.cos(gam)))
    return ca.vertcat(xdot, hdot, Vdot, gdot)


def rhs_model_expr(t, X, u, downdraft: str, model: str, k: float = K_WIND):
    """Right-hand side of the model's state: α model (x, h, V, γ; u = α), rate model (x, h, V, γ, α; u = α̇)."""
    if model == "alpha":
        return rhs_expr(t, X, u, downdraft, k)
    if model == "rate":
        return ca.vertcat(rhs_expr(t, X[0:4], X[4], downdraft, k), u)
    raise ValueError(model)


def rhs_function(downdraft: str, model: str = "alpha", k: float = K_WIND) -> ca.Function:
    nx = model_data(model)["nx"]
    t, X, a = ca.SX.sym("t"), ca.SX.sym("X", nx), ca.SX.sym("a")
    name = "f_" + downdraft.replace("-", "_") + ("" if model == "alpha" else "_" + model)
    return ca.Function(name, [t, X, a], [rhs_model_expr(t, X, a, downdraft, model, k)])


def b_function(downdraft: str) -> ca.Function:
    xs = ca.SX.sym("x")
    return ca.Function("B", [xs], [wind_B(xs, downdraft), ca.jacobian(wind_B(xs, downdraft), xs)])


# ---------------------------------------------------------------------------------------------
# simulation (guess and re-simulation)


def _segments(N: int):
    """Integration segments: the HS intervals, split at the thrust kink t0."""
    tg = np.linspace(0.0, TF, N + 1)
    segs = []
    for k in range(N):
        a, b = tg[k], tg[k + 1]
        if a < T0_BETA < b:
            segs += [(k, a, T0_BETA), (k, T0_BETA, b)]
        else:
            segs.append((k, a, b))
    return tg, segs


def simulate(f: ca.Function, N: int, alpha_of, dense: int, rtol=1e-10, atol=1e-12, x0=X0):
    """Integrate with control u(t) = alpha_of(k, t) on interval k (α model: u = α; rate model: u = α̇)
    from x0; return dense t, X, node and midpoint states, and the control at the dense times."""
    tg, segs = _segments(N)
    nx = len(x0)
    X = np.array(x0, dtype=float)
    ts, Xs, Us = [0.0], [X.copy()], [float(alpha_of(0, 0.0))]
    nodes = np.zeros((N + 1, nx))
    nodes[0] = X
    mids = np.zeros((N, nx))
    for k, a, b in segs:
        fun = lambda t, y, k=k: np.asarray(f(t, y, alpha_of(k, t))).ravel()  # noqa: E731
        sol = solve_ivp(fun, (a, b), X, method="DOP853", rtol=rtol, atol=atol, dense_output=True)
        if not sol.success:
            raise RuntimeError(sol.message)
        # dense sampling: `dense` points per HS interval (proportionally on split pieces)
        frac = (b - a) / (tg[k + 1] - tg[k])
        m = max(2, int(math.ceil(dense * frac)))
        tt = np.linspace(a, b, m + 1)[1:]
        ts.extend(tt)
        Xs.extend(sol.sol(tt).T)
        Us.extend(float(alpha_of(k, ti)) for ti in tt)
        tm = 0.5 * (tg[k] + tg[k + 1])
        if a <= tm <= b:
            mids[k] = sol.sol(tm)
        X = sol.y[:, -1].copy()
        if b == tg[k + 1]:
            nodes[k + 1] = X
    return np.array(ts), np.array(Xs), nodes, mids, np.array(Us)


def control_interpolant(tg, Un, Um, kind: str):
    """α(k, t) on interval k: the HS quadratic through (t_k, u_k), (t_m, u_m), (t_k+1, u_k+1), or linear."""
    def alpha_of(k, t):
        hk = tg[k + 1] - tg[k]
        s = (t - tg[k]) / hk
        u0, um, u1 = Un[k], Um[k], Un[k + 1]
        if kind == "quadratic":
            return u0 * (2 * s - 1) * (s - 1) + um * 4 * s * (1 - s) + u1 * s * (2 * s - 1)
        if s <= 0.5:
            return u0 + (um - u0) * 2 * s
        return um + (u1 - um) * (2 * s - 1)
    return alpha_of


def resimulate(f, N, tg, Un, Um, kind, dense, model="alpha"):
    md = model_data(model)
    ts, Xs, _, _, Us = simulate(f, N, control_interpolant(tg, Un, Um, kind), dense, x0=md["x0"])
    i = int(np.argmin(Xs[:, 1]))
    alpha = Us if model == "alpha" else Xs[:, 4]
    j = int(np.argmax(alpha))
    # interior local minima of h on the dense grid (lowest first, at most 4): for weak windshear the global
    # minimum can be the initial dip after t = 0 rather than the downburst minimum
    hh = Xs[:, 1]
    loc = [m for m in range(1, len(hh) - 1) if hh[m - 1] > hh[m] <= hh[m + 1]]
    loc = sorted(loc, key=lambda m: hh[m])[:4]
    r = {
        "min_h": float(Xs[i, 1]),
        "t_min_h": float(ts[i]),
        "x_min_h": float(Xs[i, 0]),
        "gamma_tf_error_deg": float((Xs[-1, 3] - GAMMA_F) / DEG),
        # on the dense grid; α model: the interpolated control, rate model: the integrated state
        "max_alpha_minus_alpha_max_deg": float((alpha[j] - ALPHA_MAX) / DEG),
        "t_max_alpha": float(ts[j]),
        "dense_points": int(len(ts)),
        "h_local_minima": [[float(ts[m]), float(hh[m])] for m in loc],
    }
    if model == "rate":
        r["max_abs_u_degps"] = float(np.max(np.abs(Us)) / DEG)   # the quadratic interpolant can leave ±3°/s
        r["alpha_tf_deg"] = float(Xs[-1, 4] / DEG)
        r["min_alpha_deg"] = float(np.min(Xs[:, 4]) / DEG)
    return r


# ---------------------------------------------------------------------------------------------
# Hermite–Simpson NLP


def build(downdraft: str, N: int, tol: float = 1e-8, max_iter: int = 3000, model: str = "alpha",
          k: float = K_WIND):
    """Separated Hermite–Simpson NLP for windshear intensity k; returns (solver, bounds, pack, unpack, tg)."""
    md = model_data(model)
    nx, xsc, usc = md["nx"], md["xscale"], md["uscale"]
    tg = np.linspace(0.0, TF, N + 1)
    hk = TF / N
    t = ca.SX.sym("t")
    Xs_, a_ = ca.SX.sym("X", nx), ca.SX.sym("a")
    f = ca.Function("f", [t, Xs_, a_], [rhs_model_expr(t, Xs_, a_, downdraft, model, k)])

    Zn = ca.SX.sym("Zn", nx, N + 1)       # scaled node states
    Zm = ca.SX.sym("Zm", nx, N)           # scaled midpoint states
    Vn = ca.SX.sym("Un", 1, N + 1)        # scaled node controls (α model: rad; rate model: α̇ / (3°/s))
    Vm = ca.SX.sym("Um", 1, N)            # scaled midpoint controls
    dl = ca.SX.sym("delta")               # δ / 100 ft
    sc = ca.DM(xsc)
    w = ca.vertcat(ca.vec(Zn), ca.vec(Zm), ca.vec(Vn), ca.vec(Vm), dl)

    Xn = ca.diag(sc) @ Zn
    Xm = ca.diag(sc) @ Zm
    Un, Um = (Vn, Vm) if usc == 1.0 else (usc * Vn, usc * Vm)
    Fn = f.map(N + 1)(ca.DM(tg).T, Xn, Un)
    Fm = f.map(N)(ca.DM(0.5 * (tg[:-1] + tg[1:])).T, Xm, Um)
    isc = ca.DM(1.0 / xsc)
    g_mid = ca.diag(isc) @ (Xm - 0.5 * (Xn[:, :-1] + Xn[:, 1:]) - hk / 8 * (Fn[:, :-1] - Fn[:, 1:]))
    g_simp = ca.diag(isc) @ (Xn[:, 1:] - Xn[:, :-1] - hk / 6 * (Fn[:, :-1] + 4 * Fm + Fn[:, 1:]))
    g_path = ca.vertcat(ca.vec(Zn[1, :] - dl), ca.vec(Zm[1, :] - dl))   # (h − δ)/100 ≥ 0
    g = ca.vertcat(ca.vec(g_mid), ca.vec(g_simp), g_path)
    n_eq = 2 * nx * N
    lbg = np.r_[np.zeros(n_eq), np.zeros(2 * N + 1)]
    ubg = np.r_[np.zeros(n_eq), np.full(2 * N + 1, np.inf)]

    inf = np.inf
    lo = np.r_[-inf, -inf, 1e-2, -inf, np.full(nx - 4, -inf)].reshape(nx, 1)
    hi = np.r_[inf, inf, inf, inf, np.full(nx - 4, ALPHA_MAX)].reshape(nx, 1)   # rate: α ≤ αmax (path)
    lb_n, ub_n = np.tile(lo, (1, N + 1)), np.tile(hi, (1, N + 1))
    lb_n[:, 0] = ub_n[:, 0] = md["x0"] / xsc
    lb_n[3, N] = ub_n[3, N] = GAMMA_F
    lb_m, ub_m = np.tile(lo, (1, N)), np.tile(hi, (1, N))
    lbx = np.r_[lb_n.ravel(order="F"), lb_m.ravel(order="F"), np.full(2 * N + 1, md["ulo"] / usc), -inf]
    ubx = np.r_[ub_n.ravel(order="F"), ub_m.ravel(order="F"), np.full(2 * N + 1, md["uhi"] / usc), inf]

    nlp = {"x": w, "f": -dl, "g": g}
    opts = {
        "ipopt.tol": tol,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.linear_solver": "mumps",
        "ipopt.max_iter": max_iter,
        "print_time": False,
    }
    name = "hs_" + downdraft.replace("-", "_") + ("" if model == "alpha" else "_" + model) + f"_{N}"
    solver = ca.nlpsol(name, "ipopt", nlp, opts)

    def pack(Xnodes, Xmids, Unodes, Umids, delta):
        return np.r_[(Xnodes / xsc).ravel(), (Xmids / xsc).ravel(), Unodes / usc, Umids / usc, delta / DSCALE]

    def unpack(wv):
        wv = np.asarray(wv).ravel()
        o = 0
        Xnodes = wv[o:o + nx * (N + 1)].reshape(N + 1, nx) * xsc
        o += nx * (N + 1)
        Xmids = wv[o:o + nx * N].reshape(N, nx) * xsc
        o += nx * N
        Unodes = wv[o:o + N + 1] * usc
        o += N + 1
        Umids = wv[o:o + N] * usc
        o += N
        return Xnodes, Xmids, Unodes, Umids, wv[o] * DSCALE

    return solver, {"lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}, pack, unpack, tg


def guess_constant(f, N, alpha_deg):
    """States from simulating constant α (loose tolerances), δ = min h over the nodes/midpoints."""
    a = alpha_deg * DEG
    _, _, nodes, mids, _ = simulate(f, N, lambda k, t: a, dense=2, rtol=1e-8, atol=1e-8)
    delta = float(min(nodes[:, 1].min(), mids[:, 1].min()))
    return nodes, mids, np.full(N + 1, a), np.full(N, a), delta


def guess_ramp(f, N, alpha_deg):
    """Rate model: α ramps from α0 to alpha_deg at the full rate 3°/s, then stays (u = ±3°/s, then 0);
    states (x, h, V, γ, α) from simulating that u (loose tolerances), δ = min h over the nodes/midpoints."""
    target = alpha_deg * DEG
    t_ramp = abs(target - ALPHA0) / RATE_MAX
    u_ramp = math.copysign(RATE_MAX, target - ALPHA0)

    def u_of(k, t):
        return u_ramp if t < t_ramp else 0.0

    _, _, nodes, mids, _ = simulate(f, N, u_of, dense=2, rtol=1e-8, atol=1e-8, x0=model_data("rate")["x0"])
    tg = np.linspace(0.0, TF, N + 1)
    tm = 0.5 * (tg[:-1] + tg[1:])
    delta = float(min(nodes[:, 1].min(), mids[:, 1].min()))
    return nodes, mids, np.where(tg < t_ramp, u_ramp, 0.0), np.where(tm < t_ramp, u_ramp, 0.0), delta


def solve_one(downdraft, N, start, built, fnum, dense, warm=None, model="alpha", k=K_WIND):
    solver, bounds, pack, unpack, tg = built
    if warm is not None:
        g0 = warm
        label = "warm"
    elif model == "alpha":
        g0 = guess_constant(fnum, N, start)
        label = f"alpha={start:g}deg"
    else:
        g0 = guess_ramp(fnum, N, start)
        label = f"ramp-to-{start:g}deg"
    t0 = time.perf_counter()
    sol = solver(x0=pack(*g0), **bounds)
    wall = time.perf_counter() - t0
    st = solver.stats()
    Xn, Xm, Un, Um, delta = unpack(sol["x"])
    row = {
        "model": model,
        "downdraft": downdraft,
        "k": float(k),
        "N": N,
        "start": label,
        "status": st["return_status"],
        "success": bool(st["success"]),
        "delta": float(delta),
        "min_h_nodes_mids": float(min(Xn[:, 1].min(), Xm[:, 1].min())),
        "t_min_h_nodes": float(tg[int(np.argmin(Xn[:, 1]))]),
        "x_tf": float(Xn[-1, 0]),
        "gamma_tf_deg": float(Xn[-1, 3] / DEG),
    }
    if model == "alpha":
        row.update({
            "alpha_max_active_nodes": int(np.sum(Un >= ALPHA_MAX - 1e-7)),
            "alpha_min_active_nodes": int(np.sum(Un <= ALPHA_MIN + 1e-7)),
            # midpoint control minus the mean of its nodes: a node/midpoint zigzag of fixed amplitude is an
            # O(1) inconsistency of the separated HS form (Simpson's error ~ h^5 α''^2 with α'' ~ amplitude/h^2)
            "alpha_mid_zigzag_max_deg": float(np.max(np.abs(Um - 0.5 * (Un[:-1] + Un[1:]))) / DEG),
        })
    else:
        An, Am = Xn[:, 4], Xm[:, 4]
        # active-set counts with interior-point slack: IPOPT stops ~1e-7 rad below αmax and ~1e-4 relative
        # inside ±3°/s on the constrained / bang arcs, so the thresholds are 1e-5 rad and 1e-3 · 3°/s
        row.update({
            "alpha_max_active_nodes": int(np.sum(An >= ALPHA_MAX - 1e-5)),          # state α at αmax
            "alpha_max_active_mids": int(np.sum(Am >= ALPHA_MAX - 1e-5)),
            "alpha_max_colloc_deg": float(max(An.max(), Am.max()) / DEG),
            "alpha_min_colloc_deg": float(min(An.min(), Am.min()) / DEG),
            "alpha_tf_deg": float(An[-1] / DEG),
            "u_max_active_nodes": int(np.sum(Un >= RATE_MAX * (1 - 1e-3))),
            "u_min_active_nodes": int(np.sum(Un <= -RATE_MAX * (1 - 1e-3))),
            # the same node/midpoint zigzag measure, for the control u = α̇ (deg/s)
            "u_mid_zigzag_max_degps": float(np.max(np.abs(Um - 0.5 * (Un[:-1] + Un[1:]))) / DEG),
        })
    row.update({
        "t_x_crosses_4100": float(np.interp(4100.0, Xn[:, 0], tg)),
        "iterations": int(st["iter_count"]),
        "wall_s": wall,
    })
    t1 = time.perf_counter()
    for kind in ("quadratic", "linear"):
        try:
            r = resimulate(fnum, N, tg, Un, Um, kind, dense, model)
        except RuntimeError as exc:
            r = {"error": str(exc)}
        row[f"resim_{kind}"] = r
    row["resim_wall_s"] = time.perf_counter() - t1
    return row, (Xn, Xm, Un, Um, delta)


def interpolate_solution(sol, N_from, N_to):
    """Warm start for a finer mesh: linear interpolation of the coarse nodes/midpoints."""
    Xn, Xm, Un, Um, delta = sol
    nx = Xn.shape[1]
    tf_ = np.linspace(0, TF, 2 * N_from + 1)
    Xall = np.empty((2 * N_from + 1, nx))
    Xall[0::2], Xall[1::2] = Xn, Xm
    Uall = np.empty(2 * N_from + 1)
    Uall[0::2], Uall[1::2] = Un, Um
    tt = np.linspace(0, TF, 2 * N_to + 1)
    X = np.column_stack([np.interp(tt, tf_, Xall[:, j]) for j in range(nx)])
    U = np.interp(tt, tf_, Uall)
    return X[0::2], X[1::2], U[0::2], U[1::2], delta


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--N", type=int, nargs="+", default=[200, 400])
    ap.add_argument("--downdraft", nargs="+", default=["as-printed", "continuous"],
                    choices=["as-printed", "continuous"])
    ap.add_argument("--model", default="alpha", choices=list(MODELS),
                    help="alpha: α the control (thesis); rate: α a state, control α̇, |α̇| ≤ 3°/s (Bulirsch et al. 1991)")
    ap.add_argument("--starts", type=float, nargs="+", default=[7.353, 12.0, 15.0],
                    help="starts, degrees: constant α (alpha model) or α ramped from α0 at 3°/s (rate model)")
    ap.add_argument("--no-warm", action="store_true",
                    help="skip the extra start on finer meshes interpolated from the previous mesh's best")
    ap.add_argument("--k", type=float, nargs="+", default=[K_WIND],
                    help="windshear intensities k (Wx = k A(x), Wh = k (h/h*) B(x)); default 1 (problems.md)")
    ap.add_argument("--dense", type=int, default=40, help="re-simulation samples per interval")
    ap.add_argument("--tol", type=float, default=1e-8)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)

    info = machine_info()
    rows, best_rows, checks = [], [], {}
    for dd in args.downdraft:
        Bf = b_function(dd)
        lo, dlo = Bf(4100 - 1e-9)
        hi, dhi = Bf(4100 + 1e-9)
        checks[dd] = {"B(4100-)": float(lo), "B(4100+)": float(hi), "dB(4100-)": float(dlo), "dB(4100+)": float(dhi)}
        print(f"# {dd}: B(4100-) = {float(lo):.4f}, B(4100+) = {float(hi):.4f}, "
              f"dB/dx(4100-) = {float(dlo):.4e}, dB/dx(4100+) = {float(dhi):.4e}", flush=True)
        for kw in args.k:
            fnum = rhs_function(dd, args.model, kw)
            prev = None   # the warm start is per (downdraft, k): from the previous, coarser mesh only
            for N in sorted(args.N):
                tb = time.perf_counter()
                built = build(dd, N, tol=args.tol, model=args.model, k=kw)
                build_s = time.perf_counter() - tb
                cand = []
                starts = list(args.starts) + ([None] if (prev is not None and not args.no_warm) else [])
                for s in starts:
                    warm = interpolate_solution(prev[1], prev[0], N) if s is None else None
                    row, sol = solve_one(dd, N, s, built, fnum, args.dense, warm=warm, model=args.model, k=kw)
                    row["build_s"] = build_s
                    rows.append(row)
                    cand.append((row, sol))
                    rq = row["resim_quadratic"]
                    print(f"  {args.model} {dd:10s} k={kw:g} N={N:4d} {row['start']:16s} {row['status']:28s} δ={row['delta']:9.4f} "
                          f"resim min h={rq.get('min_h', float('nan')):9.4f} @t={rq.get('t_min_h', float('nan')):6.3f} "
                          f"γ err={rq.get('gamma_tf_error_deg', float('nan')):+.2e}° "
                          f"α-αmax={rq.get('max_alpha_minus_alpha_max_deg', float('nan')):+.2e}° it={row['iterations']:4d} "
                          f"{row['wall_s']:6.1f}s", flush=True)
                ok = [c for c in cand if c[0]["success"]]
                if ok:
                    b = max(ok, key=lambda c: c[0]["delta"])
                    best_rows.append(b[0])
                    prev = (N, b[1])

    print()
    ctl = "α" if args.model == "alpha" else "α̇"
    zz = "alpha_mid_zigzag_max_deg" if args.model == "alpha" else "u_mid_zigzag_max_degps"
    nan = float("nan")
    print(f"model {args.model}; re-simulation columns: quadratic {ctl} / linear {ctl}")
    print(f"| downdraft | k | N | start | IPOPT status | δ collocation (ft) | re-sim min h (ft), quadratic {ctl} | t of min (s) "
          f"| γ(tf) error re-sim (deg) | max α − αmax re-sim (deg) | re-sim min h, linear {ctl} | γ(tf) error, linear "
          f"| max α − αmax, linear | max {ctl} zigzag ({'deg' if args.model == 'alpha' else 'deg/s'}) | iterations | wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        rq, rl = r["resim_quadratic"], r["resim_linear"]
        mark = " **best**" if r in best_rows else ""
        print(f"| {r['downdraft']} | {r['k']:g} | {r['N']} | {r['start']}{mark} | {r['status']} | {r['delta']:.4f} | "
              f"{rq.get('min_h', nan):.4f} | {rq.get('t_min_h', nan):.3f} | "
              f"{rq.get('gamma_tf_error_deg', nan):+.2e} | {rq.get('max_alpha_minus_alpha_max_deg', nan):+.2e} | "
              f"{rl.get('min_h', nan):.4f} | {rl.get('gamma_tf_error_deg', nan):+.2e} | "
              f"{rl.get('max_alpha_minus_alpha_max_deg', nan):+.2e} | "
              f"{r[zz]:.2f} | {r['iterations']} | {r['wall_s']:.1f} |")

    if args.json:
        out = {
            "benchmark": "abort_landing_collocation",
            "model": args.model,
            "description": ("Independent CasADi+IPOPT Hermite-Simpson (separated) collocation of the abort-landing "
                            "maxmin problem, " + MODEL_TEXT[args.model] + ", epigraph form; downdraft branch "
                            "4100<=x<=4600 as printed (d(4600-x)^3 - e(4600-x)^4) or continuous (+ e ...). "
                            "Re-simulation DOP853 rtol 1e-10 atol 1e-12 of the collocation control (HS quadratic and "
                            "piecewise linear)."),
            "settings": {"tol": args.tol, "linear_solver": "mumps", "hessian": "exact", "starts_deg": args.starts,
                         "warm_start_on_finer_mesh": not args.no_warm, "dense_per_interval": args.dense,
                         **({"alpha_bounds_deg": [ALPHA_MIN / DEG, ALPHA_MAX / DEG]} if args.model == "alpha" else
                            {"alpha0_deg": ALPHA0 / DEG, "alpha_max_deg": ALPHA_MAX / DEG,
                             "alpha_rate_bound_degps": RATE_MAX / DEG,
                             "start_kind": "alpha ramped from alpha0 at 3 deg/s to the start value, then held"}),
                         "tf": TF, "k": args.k[0] if len(args.k) == 1 else list(args.k)},
            "B_at_4100": checks,
            "machine": info,
            "rows": rows,
            "best": [{"model": r["model"], "downdraft": r["downdraft"], "k": r["k"], "N": r["N"], "start": r["start"],
                      "delta": r["delta"], "resim_min_h": r["resim_quadratic"].get("min_h"),
                      "resim_max_alpha_minus_alpha_max_deg": r["resim_quadratic"].get("max_alpha_minus_alpha_max_deg")}
                     for r in best_rows],
        }
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
            fh.write("\n")
    return rows


if __name__ == "__main__":
    main()
