"""Neighbouring feedback around an optimal trajectory (beyond the thesis, Ch. 6.2).

The thesis' controls are open loop; its first proposed remedy (Ch. 6.2) is to
linearize the system around the optimal trajectory (x*, u*) and regulate the
deviation with a quadratic cost.  This module does that:

* ``Nominal``: x*(t) re-simulated accurately (scipy DOP853, rtol 1e-10, dense
  output) interval by interval, so no step straddles a jump of u*;
* ``tvlqr(solution, Q, R, Qf)``: A(t) = ∂f/∂x, B(t) = ∂f/∂u of the *same traced
  model* (CasADi SX Jacobians) along (x*, u*), and the Riccati equation

      −Ṗ = AᵀP + PA − P B R⁻¹ Bᵀ P + Q,   P(T) = Qf

  integrated backward with an adaptive integrator, interval by interval
  (P is continuous across switching times, A and B jump with u*).  The gain is
  K(t) = −R⁻¹ B(t)ᵀ P(t) and the composite controller is

      u(t, x) = sat(u*(t) + K(t) (x − x*(t)))      (sat: the control bounds);

* ``simulate``: the closed loop (or the open loop u*(t)) on a possibly
  perturbed Problem, with its cost, terminal error and the maximum violation of
  every continuous constraint on a dense grid (Remark 5.7).

* ``monte_carlo``: open and closed loop on the same randomly perturbed plants
  (initial state, model coefficients passed to the example's factory).
"""

from __future__ import annotations

import inspect
import logging
import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Mapping

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from . import trace
from .barrier import Barrier
from .errors import ProblemError

__all__ = ["Linearization", "Nominal", "TVLQR", "Trajectory", "tvlqr", "simulate",
           "Perturbations", "MonteCarlo", "monte_carlo"]

log = logging.getLogger(__name__)


# -- the traced model and its Jacobians --------------------------------------------------
@dataclass(frozen=True)
class Linearization:
    """f, ∂f/∂x and ∂f/∂u of a Problem's dynamics, traced once into CasADi SX.

    ``f(t, x, u, p)`` returns the state derivative (float vector) and
    ``jac(t, x, u, p)`` returns (A, B) as float matrices (n×n, n×r).
    """

    n: int
    r: int
    _f: ca.Function = field(repr=False)
    _jac: ca.Function = field(repr=False)

    @classmethod
    def of(cls, problem) -> "Linearization":
        n, r, q = problem.n, problem.r, len(problem.params)
        t, x, u, p = ca.SX.sym("t"), ca.SX.sym("x", n), ca.SX.sym("u", r), ca.SX.sym("p", q)
        args = (t, trace.as_array(x), trace.as_array(u), trace.as_array(p))
        f = trace.symbolic(problem.dynamics, args, n, "dynamics")
        fun = ca.Function("dynamics", [t, x, u, p], [f])
        jac = ca.Function("dynamics_jacobian", [t, x, u, p], [ca.densify(ca.jacobian(f, x)), ca.densify(ca.jacobian(f, u))])
        return cls(n, r, fun, jac)

    def f(self, t, x, u, p) -> np.ndarray:
        return np.asarray(self._f(t, x, u, p)).reshape(-1)

    def jac(self, t, x, u, p) -> tuple[np.ndarray, np.ndarray]:
        A, B = self._jac(t, x, u, p)
        return np.asarray(A).reshape(self.n, self.n), np.asarray(B).reshape(self.n, self.r)

    def B_many(self, t, X, U, p) -> np.ndarray:
        """B at N points at once (t: N, X: n×N, U: r×N), shape (N, n, r)."""
        N = len(t)
        _, B = self._jac.map(N)(np.reshape(t, (1, N)), X, U, np.reshape(p, (-1, 1)))
        return np.asarray(B).reshape(self.n, N, self.r).transpose(1, 0, 2)


# -- the nominal (optimal) trajectory ----------------------------------------------------
def _intervals(solution) -> list[tuple[int, float, float]]:
    tau = np.asarray(solution.switching_times, dtype=float)
    return [(k, float(tau[k]), float(tau[k + 1])) for k in range(len(tau) - 1) if tau[k + 1] > tau[k]]


def _feedforward(solution, k: int, t0: float, t1: float):
    """u*(t) on interval k (piecewise constant or linear, as the grid says)."""
    sig = np.asarray(solution.sigma, dtype=float)
    if solution.grid["family"] == "constant":
        return lambda t, s=sig[k]: s
    return lambda t: sig[k] + (t - t0) / (t1 - t0) * (sig[k + 1] - sig[k])


@dataclass(frozen=True)
class Nominal:
    """x*(t), u*(t) of a Solution, re-simulated with DOP853 dense output per interval."""

    solution: object = field(repr=False)
    model: Linearization = field(repr=False)
    pieces: tuple = field(repr=False)   # (k, t0, t1, u_of, dense x*) per non-empty interval
    rtol: float = 1e-10
    atol: float = 1e-12

    @classmethod
    def of(cls, solution, *, rtol: float = 1e-10, atol: float = 1e-12) -> "Nominal":
        problem = _problem(solution)
        model = Linearization.of(problem)
        params, x, pieces = np.asarray(solution.params, dtype=float), problem.x0.copy(), []
        for k, t0, t1 in _intervals(solution):
            u_of = _feedforward(solution, k, t0, t1)
            sol = solve_ivp(lambda t, y: model.f(t, y, u_of(t), params), (t0, t1), x,
                            method="DOP853", rtol=rtol, atol=atol, dense_output=True)
            if not sol.success:
                raise ProblemError(f"solution: re-simulating the optimal control failed on [{t0:.6g}, {t1:.6g}]: {sol.message}")
            pieces.append((k, t0, t1, u_of, sol.sol))
            x = sol.y[:, -1]
        return cls(solution, model, tuple(pieces), rtol, atol)

    @property
    def T(self) -> float:
        return self.pieces[-1][2]

    def piece(self, t: float) -> int:
        """Index into ``pieces`` of the interval holding t (right-continuous, last closed)."""
        starts = [pc[1] for pc in self.pieces]
        return int(np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1))

    def x(self, t) -> np.ndarray:
        """x*(t) for a scalar t."""
        return self.pieces[self.piece(t)][4](t)

    def u(self, t) -> np.ndarray:
        """u*(t) for a scalar t."""
        return np.asarray(self.pieces[self.piece(t)][3](t), dtype=float)


def _problem(solution):
    if getattr(solution, "problem", None) is None:
        raise ProblemError("solution: has no Problem attached (a loaded file); "
                           "attach it with dataclasses.replace(sol, problem=...) before building feedback.")
    return solution.problem


# -- weights -------------------------------------------------------------------------------
def _weight(value, size: int, name: str, definite: bool) -> np.ndarray:
    """A symmetric weight from a scalar (×I), a vector (diagonal) or a matrix."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ProblemError(f"{name}: not numeric ({exc}); give a number, {size} diagonal entries or a {size}×{size} matrix.") from exc
    if arr.ndim == 0:
        arr = float(arr) * np.eye(size)
    elif arr.ndim == 1 and arr.size == size:
        arr = np.diag(arr)
    if arr.shape != (size, size):
        raise ProblemError(f"{name}: has shape {arr.shape}, expected ({size}, {size}) "
                           f"(or a number, or {size} diagonal entries).")
    if not np.isfinite(arr).all():
        raise ProblemError(f"{name}: contains NaN or inf; give finite numbers.")
    if not np.allclose(arr, arr.T, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(arr).max())):
        raise ProblemError(f"{name}: is not symmetric; use (M + M.T) / 2.")
    low = float(np.linalg.eigvalsh(arr).min())
    if (definite and low <= 0) or (not definite and low < -1e-12 * max(1.0, np.abs(arr).max())):
        need = "positive definite (every eigenvalue > 0)" if definite else "positive semidefinite"
        raise ProblemError(f"{name}: must be {need}; its smallest eigenvalue is {low:.3g}.")
    return arr


# -- the time-varying LQR ----------------------------------------------------------------------
@dataclass(frozen=True)
class TVLQR:
    """The composite controller u = sat(u*(t) + K(t)(x − x*(t))), K = −R⁻¹BᵀP.

    Built by ``tvlqr``.  ``riccati`` holds one dense P(t) (flattened n²) per
    piece of ``nominal``.
    """

    nominal: Nominal = field(repr=False)
    Q: np.ndarray
    R: np.ndarray
    Qf: np.ndarray
    riccati: tuple = field(repr=False)
    lower: np.ndarray
    upper: np.ndarray
    nfev: int = 0
    barrier: Barrier | None = None

    def with_barrier(self, rate: float) -> "TVLQR":
        """The same controller followed by the safety filter ``cpet.barrier.Barrier`` of rate λ."""
        return replace(self, barrier=Barrier.of(_problem(self.nominal.solution), rate))

    def P(self, t: float) -> np.ndarray:
        """The Riccati solution P(t) (n×n)."""
        n = self.nominal.model.n
        P = self.riccati[self.nominal.piece(t)](t).reshape(n, n)
        return 0.5 * (P + P.T)

    def gain(self, t: float) -> np.ndarray:
        """K(t) = −R⁻¹ B(t)ᵀ P(t), an r×n matrix."""
        return self._gain(self.nominal.piece(t), t)

    def _gain(self, i: int, t: float) -> np.ndarray:
        nom = self.nominal
        _, _, _, u_of, xs = nom.pieces[i]
        _, B = nom.model.jac(t, xs(t), u_of(t), nom.solution.params)
        n = nom.model.n
        P = self.riccati[i](t).reshape(n, n)
        return -np.linalg.solve(self.R, B.T @ (0.5 * (P + P.T)))

    def controls(self, i: int, ts: np.ndarray, X: np.ndarray) -> np.ndarray:
        """The saturated composite control at N points of piece i at once (r×N)."""
        nom, n = self.nominal, self.nominal.model.n
        _, _, _, u_of, xs = nom.pieces[i]
        U = np.stack([np.asarray(u_of(t), dtype=float) for t in ts], axis=1)
        Xs = xs(ts)
        B = nom.model.B_many(ts, Xs, U, nom.solution.params)
        P = self.riccati[i](ts).T.reshape(-1, n, n)
        P = 0.5 * (P + P.transpose(0, 2, 1))
        dx = np.asarray(X, dtype=float) - Xs
        v = np.einsum("kji,kjl,lk->ik", B, P, dx)          # Bᵀ P δx at every point
        out = np.clip(U - np.linalg.solve(self.R, v), self.lower[:, None], self.upper[:, None])
        if self.barrier is not None:
            out = self.barrier.filter_many(ts, np.asarray(X, dtype=float), out, nom.solution.params, Xs, U)
        return out

    def control(self, t: float, x, piece: int | None = None) -> np.ndarray:
        """The saturated composite control at (t, x)."""
        i = self.nominal.piece(t) if piece is None else piece
        _, _, _, u_of, xs = self.nominal.pieces[i]
        u = np.asarray(u_of(t), dtype=float) + self._gain(i, t) @ (np.asarray(x, dtype=float) - xs(t))
        u = np.clip(u, self.lower, self.upper)
        if self.barrier is not None:
            u = self.barrier.filter(t, x, u, self.nominal.solution.params, (xs(t), np.asarray(u_of(t), dtype=float)))
        return u


def tvlqr(solution, Q, R, Qf, *, rtol: float = 1e-8, atol: float = 1e-10, method: str = "DOP853",
          nominal: Nominal | None = None) -> TVLQR:
    """The time-varying LQR around an optimal trajectory.

    Parameters
    ----------
    solution : Solution
        An optimal control with its Problem attached (``solution.problem``).
    Q, R, Qf : number, vector (diagonal) or matrix
        Weights of the deviation cost ∫ δxᵀQδx + δuᵀRδu dt + δx(T)ᵀ Qf δx(T);
        Q and Qf n×n positive semidefinite, R r×r positive definite.
    rtol, atol, method : tolerances and scipy method of the backward Riccati integration.
    nominal : a ``Nominal`` already computed for ``solution`` (to share it).

    Returns
    -------
    TVLQR
        The gain K(t) = −R⁻¹B(t)ᵀP(t) and the saturated composite controller.

    Raises
    ------
    ProblemError
        For weights of the wrong shape, not symmetric or not (semi)definite,
        a solution without control (r = 0), or a Riccati integration failure.
    """
    problem = _problem(solution)
    n, r = problem.n, problem.r
    if r == 0:
        raise ProblemError("solution: the problem has no control (r = 0); there is nothing to feed back.")
    Q, R, Qf = _weight(Q, n, "Q", False), _weight(R, r, "R", True), _weight(Qf, n, "Qf", False)
    nom = Nominal.of(solution) if nominal is None else nominal
    Rinv, params = np.linalg.inv(R), np.asarray(solution.params, dtype=float)
    P, dense, nfev = Qf.ravel(), [], 0
    for _, t0, t1, u_of, xs in reversed(nom.pieces):
        def rhs(t, pflat, u_of=u_of, xs=xs):
            A, B = nom.model.jac(t, xs(t), u_of(t), params)
            Pm = pflat.reshape(n, n)
            PB = Pm @ B
            return -(A.T @ Pm + Pm @ A - PB @ Rinv @ PB.T + Q).ravel()

        sol = solve_ivp(rhs, (t1, t0), P, method=method, rtol=rtol, atol=atol, dense_output=True)
        nfev += sol.nfev
        if not sol.success:
            raise ProblemError(f"tvlqr: the Riccati integration failed on [{t0:.6g}, {t1:.6g}]: {sol.message}")
        dense.append(sol.sol)
        P = sol.y[:, -1]
    lo, hi = problem.control_bounds
    log.info("tvlqr: Riccati over %d intervals, %d evaluations", len(dense), nfev)
    return TVLQR(nom, Q, R, Qf, tuple(reversed(dense)), np.asarray(lo, float), np.asarray(hi, float), nfev)


# -- closed-loop and open-loop simulation --------------------------------------------------------
@dataclass(frozen=True)
class Trajectory:
    """One simulated run: dense samples and the figures of merit.

    ``terminal_error`` is max_j |x_j(T) − target_j| over the terminal equalities;
    ``max_violation`` is max(0, max_i max_t g_i) on the dense grid;
    ``violations`` holds each constraint's max g (negative when met with margin).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    cost: float
    terminal_errors: dict
    terminal_error: float
    violations: dict
    max_violation: float
    closed_loop: bool
    nfev: int

    def summary(self) -> dict:
        return {"cost": self.cost, "terminal_error": self.terminal_error, "max_violation": self.max_violation,
                "terminal_errors": self.terminal_errors, "violations": self.violations, "nfev": self.nfev}


def simulate(nominal: Nominal, problem=None, *, controller: TVLQR | None = None, x0=None, params=None,
             points_per_unit: int = 10_000, rtol: float = 1e-10, atol: float = 1e-12) -> Trajectory:
    """Simulate u*(t) (open loop) or the composite feedback (closed loop) on a plant.

    Parameters
    ----------
    nominal : Nominal
        The optimal trajectory (``controller.nominal`` for a closed loop).
    problem : Problem, optional
        The plant (a perturbed model); default the solution's own Problem.
        Its cost, terminal targets and continuous constraints are the ones judged.
    controller : TVLQR, optional
        None: the open-loop control u*(t).
    x0, params : initial state and system parameters of the plant (default the problem's x0
        and the solution's parameters).
    points_per_unit : dense points per unit of scaled time for the constraint check
        (10⁴, as in verify()).
    rtol, atol : DOP853 tolerances.
    """
    if controller is not None and controller.nominal is not nominal:
        raise ValueError("controller: was built on another Nominal; pass controller.nominal as nominal.")
    pb = nominal.solution.problem if problem is None else problem
    if (pb.n, pb.r) != (nominal.model.n, nominal.model.r):
        raise ProblemError(f"problem: has {pb.n} states and {pb.r} controls, the solution {nominal.model.n} and {nominal.model.r}.")
    plant = nominal.model if problem is None else Linearization.of(pb)
    params = np.asarray(nominal.solution.params if params is None else params, dtype=float)
    x = np.asarray(pb.x0 if x0 is None else x0, dtype=float).copy()
    per = max(2, math.ceil(points_per_unit / max(1, len(nominal.solution.switching_times) - 1)) + 1)
    ts, xs, us, q, nfev = [], [], [], 0.0, 0
    for i, (_, t0, t1, u_of, _) in enumerate(nominal.pieces):
        law = (lambda t, y, u_of=u_of: np.asarray(u_of(t), float)) if controller is None else \
            (lambda t, y, i=i: controller.control(t, y, piece=i))

        def rhs(t, y, law=law):
            u = law(t, y[:-1])
            return np.append(plant.f(t, y[:-1], u, params), _running(pb, t, y[:-1], u, params))

        sol = solve_ivp(rhs, (t0, t1), np.append(x, q), method="DOP853", rtol=rtol, atol=atol, dense_output=True)
        nfev += sol.nfev
        if not sol.success:
            raise ProblemError(f"simulate: the plant integration failed on [{t0:.6g}, {t1:.6g}]: {sol.message}")
        grid = np.linspace(t0, t1, per)
        X = sol.sol(grid)[:-1]
        U = np.stack([np.asarray(u_of(t), float) for t in grid], axis=1) if controller is None \
            else controller.controls(i, grid, X)
        ts.append(grid), xs.append(X), us.append(U)
        x, q = sol.y[:-1, -1], sol.y[-1, -1]
    return _judge(pb, np.concatenate(ts), np.concatenate(xs, axis=1), np.concatenate(us, axis=1),
                  x, q, params, controller is not None, nfev)


def _running(pb, t, x, u, params) -> float:
    return float(trace.numeric(pb.running_cost, (t, x, u, params), 1, "running_cost")[0]) if pb.running_cost else 0.0


def _judge(pb, t, X, U, xT, q, params, closed, nfev) -> Trajectory:
    T = float(t[-1])
    cost = q + (float(trace.numeric(pb.terminal_cost, (T, xT, params), 1, "terminal_cost")[0]) if pb.terminal_cost else 0.0)
    terminal = {name: float(xT[pb.states.index(name)] - v) for name, v in pb.terminal.items()}
    viol = {g.name: float(np.max(_path_values(g.fun, t, X, U, params))) for g in pb.path}
    return Trajectory(t, X, U, float(cost), terminal, max((abs(e) for e in terminal.values()), default=0.0),
                      viol, max([0.0] + [max(v, 0.0) for v in viol.values()]), closed, int(nfev))


def _path_values(fn, ts, X, U, params) -> np.ndarray:
    """g at every dense point: one vectorized call, pointwise if the function is not vectorizable."""
    try:
        v = np.asarray(fn(ts, X, U, params), dtype=float)
        if v.size == ts.size:
            return v.reshape(-1)
        if v.size == 1:
            return np.full(ts.size, float(v))
    except Exception:  # noqa: BLE001 - not vectorizable; evaluate point by point below
        pass
    return np.array([float(trace.numeric(fn, (t, X[:, j], U[:, j], params), 1, "path")[0]) for j, t in enumerate(ts)])


# -- Monte Carlo under perturbations ------------------------------------------------------------
@dataclass(frozen=True)
class Perturbations:
    """Random plants around the nominal one: uniform draws, independent per entry.

    Parameters
    ----------
    factory : Example or callable
        Builds the plant from keywords (``cpet.examples.get("crane")`` or its factory).
    params : {keyword: relative half-width}
        ``{"a4": 0.05}`` draws a4 uniformly in nominal·[0.95, 1.05]; the nominal value is the
        keyword's default (an Example's ``options`` first).
    x0 : {state name: absolute half-width}
        ``{"x2": 0.2}`` draws x2(0) uniformly in x2(0) ± 0.2.
    plant : callable, optional
        Turns what the factory returns into the Problem that is simulated and judged (for a
        factory that returns a MaxMin, e.g. ``lambda mm: mm.auxiliary()``); default: identity.
    """

    factory: Any
    params: Mapping[str, float] = field(default_factory=dict)
    x0: Mapping[str, float] = field(default_factory=dict)
    plant: Callable | None = None

    def __post_init__(self):
        build = getattr(self.factory, "factory", self.factory)
        if not callable(build):
            raise ValueError("perturbations.factory: give an Example or a function returning a Problem.")
        if self.plant is not None and not callable(self.plant):
            raise ValueError("perturbations.plant: give a function (factory result) -> Problem, or None.")
        defaults = {k: v.default for k, v in inspect.signature(build).parameters.items()}
        defaults.update(getattr(self.factory, "options", {}) or {})
        for key, width in self.params.items():
            if key not in defaults:
                raise ValueError(f"perturbations.params: {key!r} is not a keyword of the factory; it takes {sorted(defaults)}.")
            if not isinstance(defaults[key], (int, float)) or isinstance(defaults[key], bool):
                raise ValueError(f"perturbations.params[{key!r}]: its default {defaults[key]!r} is not a number to perturb.")
            _width(width, f"perturbations.params[{key!r}]")
        for key, width in self.x0.items():
            _width(width, f"perturbations.x0[{key!r}]")
        object.__setattr__(self, "_nominal", {k: float(defaults[k]) for k in self.params})

    def nominal(self) -> dict:
        """The unperturbed keyword values."""
        return dict(self._nominal)

    def build(self, **kw):
        """The plant for keyword values ``kw`` (an Example validates its keywords)."""
        built = self.factory.problem(**kw) if hasattr(self.factory, "problem") else self.factory(**kw)
        return built if self.plant is None else self.plant(built)

    def draw(self, n: int, seed) -> list[dict]:
        """n draws {"params": {kw: value}, "dx0": {state: offset}}, reproducible from ``seed``."""
        rng = np.random.default_rng(seed)
        keys, states = list(self.params), list(self.x0)
        rp = rng.uniform(-1.0, 1.0, size=(n, len(keys)))
        rx = rng.uniform(-1.0, 1.0, size=(n, len(states)))
        return [{"params": {k: self._nominal[k] * (1 + self.params[k] * rp[i, j]) for j, k in enumerate(keys)},
                 "dx0": {s: self.x0[s] * rx[i, j] for j, s in enumerate(states)}} for i in range(n)]


def _width(value, name: str) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise ValueError(f"{name}: got {value!r}; give a finite half-width ≥ 0.")


@dataclass(frozen=True)
class _Run:
    """One Monte Carlo run (open and closed loop on the same plant); picklable for Dask."""

    controller: TVLQR
    perturbations: Perturbations
    points_per_unit: int
    guarded: TVLQR | None = None

    def __call__(self, index: int, draw: dict) -> dict:
        start = time.process_time()
        row = {"index": index, "params": draw["params"], "dx0": draw["dx0"]}
        try:
            pb = self.perturbations.build(**draw["params"])
            x0 = pb.x0.copy()
            for name, dv in draw["dx0"].items():
                if name not in pb.states:
                    raise ProblemError(f"perturbations.x0: {name!r} is not a state; states are {list(pb.states)}.")
                x0[pb.states.index(name)] += dv
            loops = [("open", None), ("closed", self.controller)]
            loops += [("guarded", self.guarded)] if self.guarded is not None else []
            for key, ctl in loops:
                row[key] = simulate(self.controller.nominal, pb, controller=ctl, x0=x0,
                                    points_per_unit=self.points_per_unit).summary()
            row["error"] = None
        except ProblemError as exc:   # a plant that cannot be simulated is a recorded failure
            row["error"] = str(exc)
        row["cpu_seconds"] = time.process_time() - start
        return row


@dataclass(frozen=True)
class MonteCarlo:
    """Runs of ``monte_carlo``: one dict per run with its draw and each loop's figures of merit."""

    runs: list
    seed: Any
    perturbations: dict
    tol: float

    @property
    def loops(self) -> tuple:
        """"open", "closed" and, when a guarded controller ran, "guarded"."""
        guarded = any("guarded" in r for r in self.runs if r.get("error") is None)
        return ("open", "closed", "guarded") if guarded else ("open", "closed")

    def values(self, loop: str, metric: str) -> np.ndarray:
        """``metric`` ("cost", "terminal_error", "max_violation") of every successful run."""
        return np.array([r[loop][metric] for r in self.runs if r.get("error") is None], dtype=float)

    def table(self) -> dict:
        """Medians, 95th percentiles and worst cases per loop; how often constraints are violated."""
        out = {}
        for loop in self.loops:
            row = {}
            for m in ("cost", "terminal_error", "max_violation"):
                v = self.values(loop, m)
                row[m] = {"median": _stat(np.median, v), "p95": _stat(lambda a: np.percentile(a, 95), v),
                          "worst": _stat(np.max, v)}
            viol = self.values(loop, "max_violation")
            row["violated"] = int(np.sum(viol > self.tol))
            by: dict = {}
            for r in self.runs:
                for name, v in (r[loop]["violations"].items() if r.get("error") is None else ()):
                    by[name] = by.get(name, 0) + int(v > self.tol)
            row["violated_by"] = by
            row["violated_fraction"] = float(np.mean(viol > self.tol)) if viol.size else math.nan
            out[loop] = row
        ok = [r for r in self.runs if r.get("error") is None]
        out["runs"], out["failed"] = len(self.runs), len(self.runs) - len(ok)
        out["closed_better_terminal"] = int(sum(r["closed"]["terminal_error"] < r["open"]["terminal_error"] for r in ok))
        out["closed_better_violation"] = int(sum(r["closed"]["max_violation"] <= r["open"]["max_violation"] for r in ok))
        if "guarded" in self.loops:
            out["guarded_better_violation"] = int(sum(r["guarded"]["max_violation"] <= r["open"]["max_violation"] for r in ok))
            out["guarded_better_terminal"] = int(sum(r["guarded"]["terminal_error"] < r["open"]["terminal_error"] for r in ok))
        out["cpu_seconds"] = float(sum(r["cpu_seconds"] for r in self.runs))
        return out

    def to_dict(self) -> dict:
        return {"seed": self.seed, "perturbations": self.perturbations, "tol": self.tol,
                "table": self.table(), "runs": self.runs}


def _stat(fn, v) -> float:
    return float(fn(v)) if v.size else math.nan


def monte_carlo(solution, controller: TVLQR, perturbations: Perturbations, n: int, seed, *, client=None,
                tol: float = 1e-6, points_per_unit: int = 10_000, guarded: TVLQR | None = None) -> MonteCarlo:
    """Open- and closed-loop runs of ``controller`` on ``n`` randomly perturbed plants.

    Parameters
    ----------
    solution : Solution
        The optimal control the controller was built on (checked).
    controller : TVLQR
        From ``tvlqr(solution, ...)``.
    perturbations : Perturbations
        What is drawn (model keywords, initial state).
    n : int ≥ 1
        Number of runs; each run simulates the open loop u*(t) and the closed loop on the same plant.
    seed : int or numpy SeedSequence entropy
        The draws are made up front from ``numpy.random.default_rng(seed)``, so results do not
        depend on where or in which order runs execute.
    client : distributed.Client, optional
        Run on Dask (``cpet.sweep.run_tasks``); default a plain loop in this process.
    tol : a run violates the constraints when its max violation exceeds ``tol``
        (the nominal re-simulation itself has a violation of ~1e-7 or less, as verify() reports).
    points_per_unit : dense points per unit scaled time of the constraint check.
    guarded : TVLQR, optional
        A second closed loop on the same plants, usually ``controller.with_barrier(rate)``
        (the constraint-aware controller); its runs are recorded under "guarded".

    Returns
    -------
    MonteCarlo
        Per-run records and ``table()``.
    """
    if controller.nominal.solution is not solution:
        raise ValueError("controller: was built on another solution; build it with tvlqr(solution, ...).")
    if not isinstance(perturbations, Perturbations):
        raise ValueError("perturbations: give a cpet.feedback.Perturbations(factory, params=..., x0=...).")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n: got {n!r}; give the number of runs, an integer ≥ 1.")
    if guarded is not None and guarded.nominal is not controller.nominal:
        raise ValueError("guarded: was built on another trajectory; use controller.with_barrier(rate).")
    draws, task = perturbations.draw(int(n), seed), _Run(controller, perturbations, points_per_unit, guarded)
    if client is None:
        runs = [task(i, d) for i, d in enumerate(draws)]
    else:
        runs = _on_dask(client, task, draws)
    spec = {"params": dict(perturbations.params), "x0": dict(perturbations.x0), "nominal": perturbations.nominal()}
    return MonteCarlo(runs, seed, spec, tol)


def _on_dask(client, task, draws) -> list:
    from .sweep import run_tasks

    found: dict = {}

    def done(name, result, error):
        i = int(name)
        found[i] = result if error is None else {"index": i, **draws[i], "error": f"lost: {error!r}", "cpu_seconds": 0.0}

    run_tasks(client, task, {str(i): (i, d) for i, d in enumerate(draws)}, retries=1, on_done=done)
    return [found[i] for i in range(len(draws))]
