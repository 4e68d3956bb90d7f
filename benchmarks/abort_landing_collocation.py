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
at a jump).  α model only: α is the control, −10° ≤ α ≤ αmax = 17.2°.

Transcription: Hermite–Simpson, separated form, N equal intervals on [0, 40] s;
node and midpoint states and controls are variables (the control is the HS quadratic
through u_k, u_m, u_k+1).  Epigraph: maximize δ s.t. h ≥ δ at every node and
midpoint, γ(40) = 7.431°.  The whole NLP in SX, IPOPT with the exact Hessian, tol
1e-8, MUMPS.  Several starts (constant α, states from simulating that α); the best
successful solve is kept.

After IPOPT the control is re-simulated with scipy ``solve_ivp`` DOP853 (rtol 1e-10,
atol 1e-12), interval by interval (and split at the thrust kink t0), sampled on a
dense grid (``--dense`` points per interval); min h, its time and the γ(tf) error are
reported, for both the HS-quadratic and the piecewise-linear control interpolation.

    python benchmarks/abort_landing_collocation.py --N 200 400 800 \\
        --downdraft as-printed continuous --json benchmarks/results/abort_landing_collocation.json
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


def rhs_expr(t, X, alpha, downdraft: str):
    """ẋ, ḣ, V̇, γ̇ (problems.md), SX; angles in radians."""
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
    Wx = K_WIND * A
    Wh = K_WIND * (h / H_STAR) * B
    xdot = V * ca.cos(gam) + Wx
    hdot = V * ca.sin(gam) + Wh
    Wxdot = K_WIND * dA * xdot
    Whdot = K_WIND * (h / H_STAR) * dB * xdot + K_WIND * B / H_STAR * hdot
    Vdot = (thrust / M) * ca.cos(alpha + DELTA_T) - drag / M - G * ca.sin(gam) - (Wxdot * ca.cos(gam) + Whdot * ca.sin(gam))
    gdot = ((thrust / (M * V)) * ca.sin(alpha + DELTA_T) + lift / (M * V) - (G / V) * ca.cos(gam)
            + (1 / V) * (Wxdot * ca.sin(gam) - Whdot * ca.cos(gam)))
    return ca.vertcat(xdot, hdot, Vdot, gdot)


def rhs_function(downdraft: str) -> ca.Function:
    t, X, a = ca.SX.sym("t"), ca.SX.sym("X", 4), ca.SX.sym("a")
    return ca.Function("f_" + downdraft.replace("-", "_"), [t, X, a], [rhs_expr(t, X, a, downdraft)])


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


def simulate(f: ca.Function, N: int, alpha_of, dense: int, rtol=1e-10, atol=1e-12):
    """Integrate with α(t) = alpha_of(k, t) on interval k; return dense t, X and node states."""
    tg, segs = _segments(N)
    X = X0.copy()
    ts, Xs = [0.0], [X.copy()]
    nodes = np.zeros((N + 1, 4))
    nodes[0] = X
    mids = np.zeros((N, 4))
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
        tm = 0.5 * (tg[k] + tg[k + 1])
        if a <= tm <= b:
            mids[k] = sol.sol(tm)
        X = sol.y[:, -1].copy()
        if b == tg[k + 1]:
            nodes[k + 1] = X
    return np.array(ts), np.array(Xs), nodes, mids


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


def resimulate(f, N, tg, Un, Um, kind, dense):
    ts, Xs, _, _ = simulate(f, N, control_interpolant(tg, Un, Um, kind), dense)
    i = int(np.argmin(Xs[:, 1]))
    return {
        "min_h": float(Xs[i, 1]),
        "t_min_h": float(ts[i]),
        "x_min_h": float(Xs[i, 0]),
        "gamma_tf_error_deg": float((Xs[-1, 3] - GAMMA_F) / DEG),
        "dense_points": int(len(ts)),
    }


# ---------------------------------------------------------------------------------------------
# Hermite–Simpson NLP


def build(downdraft: str, N: int, tol: float = 1e-8, max_iter: int = 3000):
    """Separated Hermite–Simpson NLP; returns (solver, bounds, pack, unpack)."""
    tg = np.linspace(0.0, TF, N + 1)
    hk = TF / N
    t = ca.SX.sym("t")
    Xs_, a_ = ca.SX.sym("X", 4), ca.SX.sym("a")
    f = ca.Function("f", [t, Xs_, a_], [rhs_expr(t, Xs_, a_, downdraft)])

    Zn = ca.SX.sym("Zn", 4, N + 1)        # scaled node states
    Zm = ca.SX.sym("Zm", 4, N)            # scaled midpoint states
    Un = ca.SX.sym("Un", 1, N + 1)        # node controls (rad)
    Um = ca.SX.sym("Um", 1, N)            # midpoint controls
    dl = ca.SX.sym("delta")               # δ / 100 ft
    sc = ca.DM(XSCALE)
    w = ca.vertcat(ca.vec(Zn), ca.vec(Zm), ca.vec(Un), ca.vec(Um), dl)

    Xn = ca.diag(sc) @ Zn
    Xm = ca.diag(sc) @ Zm
    Fn = f.map(N + 1)(ca.DM(tg).T, Xn, Un)
    Fm = f.map(N)(ca.DM(0.5 * (tg[:-1] + tg[1:])).T, Xm, Um)
    isc = ca.DM(1.0 / XSCALE)
    g_mid = ca.diag(isc) @ (Xm - 0.5 * (Xn[:, :-1] + Xn[:, 1:]) - hk / 8 * (Fn[:, :-1] - Fn[:, 1:]))
    g_simp = ca.diag(isc) @ (Xn[:, 1:] - Xn[:, :-1] - hk / 6 * (Fn[:, :-1] + 4 * Fm + Fn[:, 1:]))
    g_path = ca.vertcat(ca.vec(Zn[1, :] - dl), ca.vec(Zm[1, :] - dl))   # (h − δ)/100 ≥ 0
    g = ca.vertcat(ca.vec(g_mid), ca.vec(g_simp), g_path)
    n_eq = 8 * N
    lbg = np.r_[np.zeros(n_eq), np.zeros(2 * N + 1)]
    ubg = np.r_[np.zeros(n_eq), np.full(2 * N + 1, np.inf)]

    inf = np.inf
    lb_n = np.tile(np.array([[-inf], [-inf], [1e-2], [-inf]]), (1, N + 1))
    ub_n = np.full((4, N + 1), inf)
    lb_n[:, 0] = ub_n[:, 0] = X0 / XSCALE
    lb_n[3, N] = ub_n[3, N] = GAMMA_F
    lb_m = np.tile(np.array([[-inf], [-inf], [1e-2], [-inf]]), (1, N))
    ub_m = np.full((4, N), inf)
    lbx = np.r_[lb_n.ravel(order="F"), lb_m.ravel(order="F"), np.full(2 * N + 1, ALPHA_MIN), -inf]
    ubx = np.r_[ub_n.ravel(order="F"), ub_m.ravel(order="F"), np.full(2 * N + 1, ALPHA_MAX), inf]

    nlp = {"x": w, "f": -dl, "g": g}
    opts = {
        "ipopt.tol": tol,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.linear_solver": "mumps",
        "ipopt.max_iter": max_iter,
        "print_time": False,
    }
    solver = ca.nlpsol("hs_" + downdraft.replace("-", "_") + f"_{N}", "ipopt", nlp, opts)

    def pack(Xnodes, Xmids, Unodes, Umids, delta):
        return np.r_[(Xnodes / XSCALE).ravel(), (Xmids / XSCALE).ravel(), Unodes, Umids, delta / DSCALE]

    def unpack(wv):
        wv = np.asarray(wv).ravel()
        o = 0
        Xnodes = wv[o:o + 4 * (N + 1)].reshape(N + 1, 4) * XSCALE
        o += 4 * (N + 1)
        Xmids = wv[o:o + 4 * N].reshape(N, 4) * XSCALE
        o += 4 * N
        Unodes = wv[o:o + N + 1]
        o += N + 1
        Umids = wv[o:o + N]
        o += N
        return Xnodes, Xmids, Unodes, Umids, wv[o] * DSCALE

    return solver, {"lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}, pack, unpack, tg


def guess_constant(f, N, alpha_deg):
    """States from simulating constant α (loose tolerances), δ = min h over the nodes/midpoints."""
    a = alpha_deg * DEG
    _, _, nodes, mids = simulate(f, N, lambda k, t: a, dense=2, rtol=1e-8, atol=1e-8)
    delta = float(min(nodes[:, 1].min(), mids[:, 1].min()))
    return nodes, mids, np.full(N + 1, a), np.full(N, a), delta


def solve_one(downdraft, N, start, built, fnum, dense, warm=None):
    solver, bounds, pack, unpack, tg = built
    if warm is not None:
        g0 = warm
        label = "warm"
    else:
        g0 = guess_constant(fnum, N, start)
        label = f"alpha={start:g}deg"
    t0 = time.perf_counter()
    sol = solver(x0=pack(*g0), **bounds)
    wall = time.perf_counter() - t0
    st = solver.stats()
    Xn, Xm, Un, Um, delta = unpack(sol["x"])
    row = {
        "downdraft": downdraft,
        "N": N,
        "start": label,
        "status": st["return_status"],
        "success": bool(st["success"]),
        "delta": float(delta),
        "min_h_nodes_mids": float(min(Xn[:, 1].min(), Xm[:, 1].min())),
        "t_min_h_nodes": float(tg[int(np.argmin(Xn[:, 1]))]),
        "x_tf": float(Xn[-1, 0]),
        "gamma_tf_deg": float(Xn[-1, 3] / DEG),
        "alpha_max_active_nodes": int(np.sum(Un >= ALPHA_MAX - 1e-7)),
        "alpha_min_active_nodes": int(np.sum(Un <= ALPHA_MIN + 1e-7)),
        # midpoint control minus the mean of its nodes: a node/midpoint zigzag of fixed amplitude is an
        # O(1) inconsistency of the separated HS form (Simpson's error ~ h^5 α''^2 with α'' ~ amplitude/h^2)
        "alpha_mid_zigzag_max_deg": float(np.max(np.abs(Um - 0.5 * (Un[:-1] + Un[1:]))) / DEG),
        "t_x_crosses_4100": float(np.interp(4100.0, Xn[:, 0], tg)),
        "iterations": int(st["iter_count"]),
        "wall_s": wall,
    }
    t1 = time.perf_counter()
    for kind in ("quadratic", "linear"):
        try:
            r = resimulate(fnum, N, tg, Un, Um, kind, dense)
        except RuntimeError as exc:
            r = {"error": str(exc)}
        row[f"resim_{kind}"] = r
    row["resim_wall_s"] = time.perf_counter() - t1
    return row, (Xn, Xm, Un, Um, delta)


def interpolate_solution(sol, N_from, N_to):
    """Warm start for a finer mesh: linear interpolation of the coarse nodes/midpoints."""
    Xn, Xm, Un, Um, delta = sol
    tf_ = np.linspace(0, TF, 2 * N_from + 1)
    Xall = np.empty((2 * N_from + 1, 4))
    Xall[0::2], Xall[1::2] = Xn, Xm
    Uall = np.empty(2 * N_from + 1)
    Uall[0::2], Uall[1::2] = Un, Um
    tt = np.linspace(0, TF, 2 * N_to + 1)
    X = np.column_stack([np.interp(tt, tf_, Xall[:, j]) for j in range(4)])
    U = np.interp(tt, tf_, Uall)
    return X[0::2], X[1::2], U[0::2], U[1::2], delta


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--N", type=int, nargs="+", default=[200, 400])
    ap.add_argument("--downdraft", nargs="+", default=["as-printed", "continuous"],
                    choices=["as-printed", "continuous"])
    ap.add_argument("--starts", type=float, nargs="+", default=[7.353, 12.0, 15.0],
                    help="constant-α starts, degrees")
    ap.add_argument("--no-warm", action="store_true",
                    help="skip the extra start on finer meshes interpolated from the previous mesh's best")
    ap.add_argument("--dense", type=int, default=40, help="re-simulation samples per interval")
    ap.add_argument("--tol", type=float, default=1e-8)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)

    info = machine_info()
    rows, best_rows, checks = [], [], {}
    for dd in args.downdraft:
        fnum = rhs_function(dd)
        Bf = b_function(dd)
        lo, dlo = Bf(4100 - 1e-9)
        hi, dhi = Bf(4100 + 1e-9)
        checks[dd] = {"B(4100-)": float(lo), "B(4100+)": float(hi), "dB(4100-)": float(dlo), "dB(4100+)": float(dhi)}
        print(f"# {dd}: B(4100-) = {float(lo):.4f}, B(4100+) = {float(hi):.4f}, "
              f"dB/dx(4100-) = {float(dlo):.4e}, dB/dx(4100+) = {float(dhi):.4e}", flush=True)
        prev = None
        for N in sorted(args.N):
            tb = time.perf_counter()
            built = build(dd, N, tol=args.tol)
            build_s = time.perf_counter() - tb
            cand = []
            starts = list(args.starts) + ([None] if (prev is not None and not args.no_warm) else [])
            for s in starts:
                warm = interpolate_solution(prev[1], prev[0], N) if s is None else None
                row, sol = solve_one(dd, N, s, built, fnum, args.dense, warm=warm)
                row["build_s"] = build_s
                rows.append(row)
                cand.append((row, sol))
                rq = row["resim_quadratic"]
                print(f"  {dd:10s} N={N:4d} {row['start']:16s} {row['status']:28s} δ={row['delta']:9.4f} "
                      f"resim min h={rq.get('min_h', float('nan')):9.4f} @t={rq.get('t_min_h', float('nan')):6.3f} "
                      f"γ err={rq.get('gamma_tf_error_deg', float('nan')):+.2e}° it={row['iterations']:4d} "
                      f"{row['wall_s']:6.1f}s", flush=True)
            ok = [c for c in cand if c[0]["success"]]
            if ok:
                b = max(ok, key=lambda c: c[0]["delta"])
                best_rows.append(b[0])
                prev = (N, b[1])

    print()
    print("| downdraft | N | start | IPOPT status | δ collocation (ft) | re-sim min h (ft), quadratic α | t of min (s) "
          "| γ(tf) error re-sim (deg) | re-sim min h, linear α | max α zigzag (deg) | iterations | wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        rq, rl = r["resim_quadratic"], r["resim_linear"]
        mark = " **best**" if r in best_rows else ""
        print(f"| {r['downdraft']} | {r['N']} | {r['start']}{mark} | {r['status']} | {r['delta']:.4f} | "
              f"{rq.get('min_h', float('nan')):.4f} | {rq.get('t_min_h', float('nan')):.3f} | "
              f"{rq.get('gamma_tf_error_deg', float('nan')):+.2e} | {rl.get('min_h', float('nan')):.4f} | "
              f"{r['alpha_mid_zigzag_max_deg']:.2f} | {r['iterations']} | {r['wall_s']:.1f} |")

    if args.json:
        out = {
            "benchmark": "abort_landing_collocation",
            "description": ("Independent CasADi+IPOPT Hermite-Simpson (separated) collocation of the abort-landing "
                            "maxmin problem, alpha model, epigraph form; downdraft branch 4100<=x<=4600 as printed "
                            "(d(4600-x)^3 - e(4600-x)^4) or continuous (+ e ...). Re-simulation DOP853 rtol 1e-10 "
                            "atol 1e-12 of the collocation control (HS quadratic and piecewise linear)."),
            "settings": {"tol": args.tol, "linear_solver": "mumps", "hessian": "exact", "starts_deg": args.starts,
                         "warm_start_on_finer_mesh": not args.no_warm, "dense_per_interval": args.dense,
                         "alpha_bounds_deg": [ALPHA_MIN / DEG, ALPHA_MAX / DEG], "tf": TF, "k": K_WIND},
            "B_at_4100": checks,
            "machine": info,
            "rows": rows,
            "best": [{"downdraft": r["downdraft"], "N": r["N"], "start": r["start"], "delta": r["delta"],
                      "resim_min_h": r["resim_quadratic"].get("min_h")} for r in best_rows],
        }
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
            fh.write("\n")
    return rows


if __name__ == "__main__":
    main()
