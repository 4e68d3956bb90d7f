"""Multiple shooting: the interval-boundary states become decisions, continuity becomes constraints.

Single shooting (``cpet.evaluate``) integrates the time-scaled system (3.13) once from x0
through all p intervals, so every functional depends on every decision before it and its
Hessian is dense.  Multiple shooting lifts the NLP: the states x at the interior boundaries
s = k/p, X_1 … X_{p−1}, are decisions too.  Interval k starts from (X_k, t_k, 0), with
X_0 = x0 and t_k = Σ_{j<k} θ_j / p, and the continuity constraints

    I_k^x(X_k, σ_k, σ_{k+1}, θ_k, p) − X_{k+1} = 0 ,   k = 0 … p−2,

tie them together, where I_k is the same m-step RK map of interval k as in single shooting.
The integrals Q of (3.8) are not lifted: each interval integrates its own part from 0 and
Q = Σ_k ΔQ_k, so a cost or a penalty integral is as exact as in single shooting and not only
to the continuity tolerance (lifted, a constraint-violation integral Δ of order 1e-10 can hide
in a continuity residual of 1e-8).  Every functional then reads the last interval's states
and the interval sums, each pointwise row of interval k reads (X_k, t_k, σ_k, θ_k) only, and
the constraint Jacobian and the Hessian of the Lagrangian are block-sparse (one block per
interval, coupled through the switching times, the system parameters and the strategy's
variables).  At a point where continuity holds the
lifted functionals equal the single-shooting ones, so the same strategies, verify() and
Solution sit on top: :class:`MultipleShooting` wraps an NLP backend, lifts each NLP it is
given, and hands back the control decisions z with the single-shooting values at z.

The boundary states start from the single-shooting sweep of the start point (continuity holds
there), unless that sweep runs away (``ShootingEvaluator.lift``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from .errors import OptionsError
from .evaluate import (_at_waypoints, _interval_columns, _interval_function, _output_function, _point_function,
                       nodewise_rows)
from .evaluate import _pointwise_function, _step_function
from .integrate import tableau
from .nlp.base import NLP, NLPBackend, NLPResult, NLPStatus, fixed_result, locate_nonfinite

__all__ = ["MultipleShooting", "ShootingEvaluator", "FORMULATIONS", "WHEN", "formulated", "boundary_start",
           "boundary_scales", "start_times"]

FORMULATIONS = ("auto", "single-shooting", "multiple-shooting")
"""``solve(formulation=...)``: "auto" (``formulated``'s rule), or either one for every NLP of the solve."""
#: A start whose single-shooting sweep carries a state beyond this many times its scale
#: (max(|x0|, |target|, 1)) starts the boundary states on a straight line instead (``lift``).
GROWTH = 1e3
_LIFTED: dict = {}   # structure key of the single-shooting evaluator -> {"F", "graph", "seconds", "FJ" once built}


def _lifted_functions(fs) -> dict:
    """{"F": F(ζ, data, w) of the lifted NLP, "graph": (ζ, data, w, F), "seconds"}, ζ = (z, X_1 … X_{p−1}):
    the single-shooting functionals (outputs, then pointwise rows, then nodewise rows), then the continuity rows.

    One MX graph over the interval function (SX, m RK steps) mapped over the p intervals: it
    builds in milliseconds, and CasADi differentiates it interval by interval (the derivatives of
    the map are maps of the interval's derivatives), which keeps the Jacobian and the Hessian of
    the Lagrangian block-sparse."""
    start = time.perf_counter()
    lay, pb = fs.layout, fs.layout.problem
    grid, tab = lay.grid, tableau(lay.grid.scheme)
    n, nq, p, fam = pb.n, len(fs.integrands), grid.p, grid.family
    pw_f = _pointwise_function(fs)
    interval = _interval_function(_step_function(_point_function(fs), tab, lay, 1.0 / (p * grid.steps), pw_f),
                                  tab, pb.r, grid.steps, fam)
    zeta = ca.MX.sym("zeta", lay.n + n * (p - 1))
    data, w = ca.MX.sym("data", fs.n_data), ca.MX.sym("w", fs.n_w)
    z, X = zeta[: lay.n], ca.reshape(zeta[lay.n:], n, p - 1)
    x0, T_fixed, targets = data[:n], data[n], data[n + 1:]
    S, Sk, Sk1, TH, params, e = _interval_columns(lay, z, T_fixed)
    t_start = start_times(TH, p)
    starts = ca.vertcat(ca.horzcat(x0, X), t_start, ca.MX.zeros(nq, p))
    out = interval.map("intervals", "serial", p, [4, 5, 6], [])(starts, Sk, Sk1, TH, params, w, e)
    ends = out if pw_f is None else out[0]
    yN = ca.vertcat(ends[: n + 1, p - 1], ca.sum2(ends[n + 1:, :]))           # Q = Σ_k ΔQ_k
    tw, xw = _at_waypoints(ca.horzcat(starts, yN), lay.waypoint_k, n)
    F = _output_function(fs)(yN[n], yN[:n], params, w, e, yN[n + 1:], targets, T_fixed, tw, xw)
    if pw_f is not None:   # the pointwise rows, as in single shooting: every stage point, then T
        u_end = fam.stage(S[:, p - 1], S[:, fam.right_index(p - 1)], 1.0)
        F = ca.vertcat(F, ca.vec(out[1]), pw_f(yN[n], yN[:n], u_end, params, w, e))
    F = ca.vertcat(F, nodewise_rows(fs, z, w), ca.vec(ends[:n, : p - 1] - X))
    fun = ca.Function("F_ms", [zeta, data, w], [F])
    return {"F": fun, "graph": (zeta, data, w, F), "seconds": time.perf_counter() - start}


class ShootingEvaluator:
    """The lifted NLP's functionals and exact Jacobian, built on a single-shooting Evaluator.

    Decisions ζ = (z, vec(X)), X = [X_1 … X_{p−1}] (n × p−1);
    F(ζ) = (the base evaluator's functionals with interval k started from X_k, the continuity
    residuals).  Its function is an MX graph whose derivatives CasADi takes itself, block-sparse
    (``graph_derivatives``): IPOPT gets the graph and no derivative functions of cpet's own.
    """

    dense_hessian = False
    graph_derivatives = True

    def __init__(self, base):
        self.base, self.fs, self.problem = base, base.fs, base.problem
        self.data, self.layout = base.data, base.layout
        self.key = base.key + ":multiple-shooting"
        self.rebuilt = base.key not in _LIFTED
        if self.rebuilt:
            _LIFTED[base.key] = _lifted_functions(base.fs)
        self._lifted = _LIFTED[base.key]
        self._fun = self._lifted["F"]
        grid = base.layout.grid
        self.n_z, self.n_lift = base.layout.n, base.problem.n * (grid.p - 1)
        self.nfev = self.njev = 0

    @property
    def build_seconds(self) -> float:
        return self._lifted["seconds"] if self.rebuilt else 0.0

    @property
    def function(self) -> ca.Function:
        return self._fun

    def values(self, zeta, w=(), data=None) -> np.ndarray:
        self.nfev += 1
        return np.asarray(self._fun(zeta, self._data(data), _w(w, self.fs.n_w))).reshape(-1)

    def values_and_jacobian(self, zeta, w=(), data=None):
        self.njev += 1
        F, J = self.jacobian_function()(zeta, self._data(data), _w(w, self.fs.n_w))
        return np.asarray(F).reshape(-1), np.asarray(J)

    def jacobian_function(self) -> ca.Function:
        """(ζ, data, w) -> (F, dF/dζ), built on first request: IPOPT differentiates the graph itself
        and never asks, and ``ca.jacobian`` is most of the lifted build (0.32 of 0.33 s, the crane
        at p = 100 with the pointwise rows)."""
        lifted = self._lifted
        if "FJ" not in lifted:
            start = time.perf_counter()
            zeta, data, w, F = lifted["graph"]
            lifted["FJ"] = ca.Function("FJ_ms", [zeta, data, w], [F, ca.jacobian(F, zeta)])
            lifted["seconds"] += time.perf_counter() - start
        return lifted["FJ"]

    def _data(self, data) -> np.ndarray:
        return self.data if data is None else np.asarray(data, dtype=float)

    def trajectory(self, zeta, w=(), data=None):
        """The single-shooting trajectory of the control part of ζ (for diagnoses)."""
        return self.base.trajectory(np.asarray(zeta)[: self.n_z], w, data)

    def lift(self, z, w, data) -> np.ndarray:
        """ζ = (z, boundary states): those of z's single-shooting sweep, where continuity holds
        exactly; a state that this sweep carries beyond ``GROWTH`` times its own scale (``_scales``),
        or to NaN, starts on the straight line from x0 to its terminal target (x0 without one)
        instead: an unstable sweep is what multiple shooting need not follow."""
        Y, _ = self.base._sweep(np.asarray(z, dtype=float), _w(w, self.fs.n_w), self._data(data))
        grid, n = self.layout.grid, self.problem.n
        X = boundary_start(self.problem, Y[:n, grid.steps:grid.steps * grid.p:grid.steps])   # s = k/p, k = 1 … p−1
        return np.concatenate([z, X.reshape(-1, order="F")])

    def typical(self, zeta, D) -> np.ndarray:
        """Typical magnitudes of ζ: D for z; for each boundary state the largest |X| of its state
        over the boundaries, at least the state's scale (``_scales``)."""
        X = np.asarray(zeta[self.n_z:]).reshape(self.problem.n, -1, order="F")
        return np.concatenate([np.asarray(D, dtype=float), np.tile(boundary_scales(self.problem, X), X.shape[1])])


def boundary_start(problem, X) -> np.ndarray:
    """The boundary states X (n × (p − 1)) of a single-shooting sweep as a start of the lifted NLP: a
    state that the sweep carries beyond ``GROWTH`` times its scale (``_scales``), or to NaN, on the
    straight line from x0 to its terminal target (x0 without one) instead."""
    X = np.array(X, dtype=float)
    x0, target, scale = _scales(problem)
    with np.errstate(invalid="ignore"):
        wild = ~np.all(np.isfinite(X) & (np.abs(X) <= GROWTH * scale[:, None]), axis=1)
    if wild.any():
        p = X.shape[1] + 1
        X[wild] = (x0[:, None] + np.outer(target - x0, np.arange(1, p) / p))[wild]
    return X


def boundary_scales(problem, X) -> np.ndarray:
    """Each state's typical magnitude over the boundary states X (n × (p − 1)): its largest |X|, at least
    the state's scale (``_scales``)."""
    return np.maximum(np.abs(np.asarray(X, dtype=float)).max(axis=1, initial=0.0), _scales(problem)[2])


def start_times(theta, p: int):
    """t_k = Σ_{j<k} θ_j / p, k = 0 … p − 1, of a 1 × p row θ (MX): where each interval starts."""
    return ca.mtimes(theta, ca.DM(np.triu(np.ones((p, p)), 1))) / p


def _scales(problem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x0, the terminal target of each state (x0 without one), max(|x0|, |target|, 1)) per state."""
    x0 = np.asarray(problem.x0, dtype=float)
    target = np.array([problem.terminal.get(name, x0[i]) for i, name in enumerate(problem.states)], dtype=float)
    return x0, target, np.maximum(np.maximum(np.abs(x0), np.abs(target)), 1.0)


def _w(w, n_w: int) -> np.ndarray:
    w = np.asarray(w, dtype=float).reshape(-1)
    if w.size != n_w:
        raise ValueError(f"w: got {w.size} strategy numbers, the functionals take {n_w}.")
    return w


WHEN = ("always", "non-finite")
"""``MultipleShooting.when``: lift every NLP, or only one on equal intervals whose single-shooting
functionals are NaN or inf at its start point."""


@dataclass(frozen=True, repr=False)
class MultipleShooting(NLPBackend):
    """An NLP backend on the multiple-shooting lift of the NLPs it solves.

    ``inner`` solves the lifted NLP (IPOPT by default: its exact Hessian is then block-sparse).
    ``when`` (``WHEN``): "always" lifts every NLP; "non-finite" solves an NLP in single shooting
    with ``inner`` and, when that ends NUMERICAL on equal intervals because the single-shooting
    functionals are NaN or inf at the start point (the sweep from x0 runs away), solves the lifted
    NLP instead, its result message saying so.  The result carries the control decisions z, the
    single-shooting functionals at z, the multipliers of the original rows, and in ``lam_lifted``
    those of the continuity rows (a warm start of the next outer step).
    """

    inner: NLPBackend = field(default=None)
    when: str = "always"

    def __post_init__(self):
        inner = self.inner
        if inner is None:
            from .nlp.ipopt import IPOPT

            inner = IPOPT()
        if isinstance(inner, MultipleShooting) or not isinstance(inner, NLPBackend):
            raise OptionsError(f"MultipleShooting.inner: got {inner!r}; give an NLP backend such as IPOPT() or SLSQP().")
        if not isinstance(self.when, str) or self.when not in WHEN:
            raise OptionsError(f"MultipleShooting.when: got {self.when!r}; use one of {WHEN}.")
        object.__setattr__(self, "inner", inner)

    @property
    def name(self) -> str:
        """The inner backend's name, with ", multiple shooting" when every NLP is lifted (with
        "non-finite" the message of a lifted NLP's result says so)."""
        return f"{self.inner.name}, multiple shooting" if self.when == "always" else self.inner.name

    def check_size(self, n: int, m: int) -> None:
        self.inner.check_size(n, m)

    def settings(self) -> dict:
        formulation = "multiple-shooting" if self.when == "always" else "multiple shooting where single shooting is non-finite"
        return {"formulation": formulation, **self.inner.settings()}

    def solve(self, nlp: NLP, callback=None) -> NLPResult:
        """Lift ``nlp`` (``when``), solve it with ``inner``, return the control part (an NLP with every
        decision fixed by its bounds is evaluated at its one point, as every backend does)."""
        fixed = fixed_result(nlp)
        if fixed is not None:
            return fixed
        if self.when == "non-finite":
            single = self.inner.solve(nlp, callback)
            reason = self._runaway(nlp) if single.status is NLPStatus.NUMERICAL else None
            if reason is None:
                return single
            res = self._lifted_solve(nlp, callback)
            return replace(res, message=f"multiple shooting ({reason}): {res.message}", nit=res.nit + single.nit)
        return self._lifted_solve(nlp, callback)

    def _runaway(self, nlp: NLP) -> str | None:
        """After a NUMERICAL single-shooting solve: why single shooting cannot start ``nlp`` (its
        functionals NaN or inf at z0; a healthy solve is not asked, so it costs no sweep), when it is lifted
        instead: on equal intervals, within the inner backend's size limit; else None.  A time-scaled
        NLP is not lifted: the Goddard rocket's, lifted, took SLSQP 24 s to its iteration limit, where the
        start pipeline's guess starts find the optimum in under a second."""
        grid = nlp.evaluator.layout.grid
        z0 = np.clip(nlp.z0, nlp.lbz, nlp.ubz)
        if grid.time_scaling or np.all(np.isfinite(nlp.values(z0))):
            return None
        n_lift = nlp.evaluator.problem.n * (grid.p - 1)
        try:
            self.inner.check_size(z0.size + n_lift, nlp.lbg.size + n_lift)
        except OptionsError:
            return None
        return f"the single-shooting functionals are NaN or inf at the start: {locate_nonfinite(nlp, z0)}"

    def _lifted_solve(self, nlp: NLP, callback) -> NLPResult:
        """The lifted NLP solved by ``inner``, restricted to z."""
        base = nlp.evaluator
        ev = ShootingEvaluator(base)
        zeta0 = ev.lift(np.clip(nlp.z0, nlp.lbz, nlp.ubz), nlp.w, nlp.data)
        inf = np.full(ev.n_lift, np.inf)
        lam_z0, lam_g0 = nlp.lam_z0, nlp.lam_g0
        if lam_z0 is not None and lam_g0 is not None:
            lz, lg = nlp.lam_lifted0 if nlp.lam_lifted0 is not None else (np.zeros(ev.n_lift), np.zeros(ev.n_lift))
            lam_z0, lam_g0 = np.concatenate([lam_z0, lz]), np.concatenate([lam_g0, lg])
        lifted = NLP(ev, nlp.w, zeta0, np.concatenate([nlp.lbz, -inf]), np.concatenate([nlp.ubz, inf]),
                     np.concatenate([nlp.lbg, np.zeros(ev.n_lift)]), np.concatenate([nlp.ubg, np.zeros(ev.n_lift)]),
                     scale=ev.typical(zeta0, nlp.typical()), data=nlp.data, lam_z0=lam_z0, lam_g0=lam_g0,
                     maxiter=nlp.maxiter)
        res = self.inner.solve(lifted, callback)
        nz, m = ev.n_z, nlp.lbg.size
        z = np.clip(res.z[:nz], nlp.lbz, nlp.ubz)
        F = nlp.values(z)
        out = replace(res, z=z, f=float(F[0]))
        if res.lam_z is not None and res.lam_g is not None:
            out = replace(out, lam_z=res.lam_z[:nz], lam_g=res.lam_g[:m], lam_lifted=(res.lam_z[nz:], res.lam_g[m:]))
        return out


def formulated(backend_: NLPBackend, formulation: str, strategy=None, grid=None) -> NLPBackend:
    """The backend that solves each NLP of ``strategy`` on ``grid`` in ``formulation`` (``FORMULATIONS``).

    "auto" lifts every NLP of the pointwise strategy on IPOPT with equal intervals (``_lifts``), and
    otherwise only an NLP on equal intervals whose single-shooting functionals are NaN or inf at its
    start (``MultipleShooting(when="non-finite")``: a sweep from x0 that runs away, where single
    shooting stops with nothing; the Goddard rocket from the default guess).

    The rule is what ``benchmarks/shooting.py`` measured (``docs/performance.md``, three thesis
    examples at p = 20 and every zoo problem at its P, each solve cold in its own process): lifted,
    the pointwise strategy on IPOPT with equal intervals ran faster on each of the 8 problems where
    both formulations succeed, to the same costs (median 0.69 of the single-shooting seconds, at most
    0.90), where its many stage-point rows make single shooting's Jacobian dense.  Elsewhere lifting
    did not pay as a rule: the direct strategy (median 0.86, but 4.3× slower on the hanging chain);
    the exact penalty, whose violation integrals of ~1e-10 near an optimum sit below the continuity
    residuals IPOPT tolerates on the way (rayleigh 3.9× slower, the crane and orbit raising past the
    time limit; better only where single shooting stalled, bryson-denham and the tumor problem);
    time-scaled grids (median 1.3×, worse local minima as often as better ones); and SLSQP, whose
    quasi-Newton QP is dense in the n·(p−1) added decisions.
    """
    if not isinstance(formulation, str) or formulation not in FORMULATIONS:
        raise OptionsError(f"formulation: got {formulation!r}; use one of {FORMULATIONS} ('auto': multiple shooting "
                           "for pointwise solves on IPOPT with equal intervals and for an NLP that single shooting "
                           "cannot start, single shooting otherwise).")
    if isinstance(backend_, MultipleShooting):
        if formulation == "single-shooting":
            raise OptionsError("formulation: 'single-shooting' with a MultipleShooting backend; give the inner backend "
                               "itself, or formulation='multiple-shooting'.")
        return backend_
    if formulation == "multiple-shooting" or (formulation == "auto" and _lifts(backend_, strategy, grid)):
        return MultipleShooting(backend_)
    if formulation == "auto":
        return MultipleShooting(backend_, when="non-finite")
    return backend_


def _lifts(backend_: NLPBackend, strategy, grid) -> bool:
    """Whether "auto" lifts every NLP: the pointwise strategy on IPOPT with equal intervals (``formulated``)."""
    from .nlp.ipopt import IPOPT
    from .strategies import Pointwise

    equal = grid is not None and not grid.time_scaling
    return isinstance(backend_, IPOPT) and isinstance(strategy, Pointwise) and equal
