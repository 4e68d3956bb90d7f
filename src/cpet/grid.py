"""Control parameterization and the time-scaling transform (thesis Ch. 3.3, 5.3).

The horizon is mapped to s ∈ [0, 1] with p equal intervals [(k-1)/p, k/p).
On interval k, dt/ds = θ_k, so the switching times τ_k = Σ_{i≤k} θ_i / p become
decision variables ((3.13), (5.18)).  Without time scaling θ_k = T on every
interval (a datum for fixed T, one decision variable for free T).

The decision vector is z = [σ, θ, T, params, extra] where each block may be
empty: σ are the control heights (p × r piecewise constant, (p+1) × r node
values piecewise linear), θ the p durations (time scaling on), T the free
horizon (time scaling off), params the system parameters, extra the
strategy's own variables (the ε of the exact penalty).
"""

from __future__ import annotations

from dataclasses import dataclass
import numpy as np

from .errors import ProblemError
from .problem import Problem

__all__ = ["ControlGrid", "Layout"]

FAMILIES = ("constant", "linear")
DEFAULT_TOTAL_STEPS = 400


@dataclass(frozen=True)
class ControlGrid:
    """How controls and time are parameterized.

    Parameters
    ----------
    p : number of control intervals.
    family : "constant" (piecewise constant, the thesis) or "linear" (continuous piecewise linear).
    time_scaling : switching times as decision variables (θ durations).
    steps : RK steps per interval; default max(4, ceil(400 / p)).
    scheme : name of the Runge–Kutta tableau in ``cpet.integrate``.
    """

    p: int = 10
    family: str = "constant"
    time_scaling: bool = True
    steps: int | None = None
    scheme: str = "rk4"

    def __post_init__(self):
        if isinstance(self.p, bool) or not isinstance(self.p, (int, np.integer)) or self.p <= 0:
            raise ProblemError(f"ControlGrid.p: got {self.p!r}; the number of intervals must be an integer ≥ 1.")
        if not isinstance(self.time_scaling, (bool, np.bool_)):
            raise ProblemError(f"ControlGrid.time_scaling: got {self.time_scaling!r}; give True (switching times are "
                               "decisions) or False (equal intervals).")
        if self.family not in FAMILIES:
            raise ProblemError(f"ControlGrid.family: got {self.family!r}; use one of {FAMILIES}.")
        if self.steps is None:
            object.__setattr__(self, "steps", max(4, -(-DEFAULT_TOTAL_STEPS // int(self.p))))
        if isinstance(self.steps, bool) or not isinstance(self.steps, (int, np.integer)) or self.steps <= 0:
            raise ProblemError(f"ControlGrid.steps: got {self.steps!r}; give an integer ≥ 1 (RK steps per interval).")
        from .integrate import tableau

        tableau(self.scheme)  # raises for an unknown scheme
        object.__setattr__(self, "p", int(self.p))
        object.__setattr__(self, "steps", int(self.steps))

    def layout(self, problem: Problem, n_extra: int = 0) -> "Layout":
        return Layout(self, problem, n_extra)

    def key(self) -> tuple:
        return (self.p, self.family, self.time_scaling, self.steps, self.scheme)


class Layout:
    """Where each block of z lives, its bounds, and its map to (σ, θ, params)."""

    def __init__(self, grid: ControlGrid, problem: Problem, n_extra: int = 0):
        self.grid, self.problem = grid, problem
        p, r = grid.p, problem.r
        self.n_nodes = p + 1 if grid.family == "linear" else p
        sizes = {
            "sigma": self.n_nodes * r,
            "theta": p if grid.time_scaling else 0,
            "T": 1 if (problem.free_T and not grid.time_scaling) else 0,
            "params": len(problem.params),
            "extra": n_extra,
        }
        self.slices, start = {}, 0
        for name, size in sizes.items():
            self.slices[name] = slice(start, start + size)
            start += size
        self.n = start

    @property
    def n_core(self) -> int:
        """Length of z without the strategy's own variables."""
        return self.slices["extra"].start

    # -- bounds ---------------------------------------------------------------
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        pb, p = self.problem, self.grid.p
        lb, ub = np.full(self.n, -np.inf), np.full(self.n, np.inf)
        ulo, uhi = pb.control_bounds
        lb[self.slices["sigma"]] = np.tile(ulo, self.n_nodes)
        ub[self.slices["sigma"]] = np.tile(uhi, self.n_nodes)
        T_lo, T_hi = pb.T_bounds
        lb[self.slices["theta"]], ub[self.slices["theta"]] = 0.0, p * T_hi
        lb[self.slices["T"]], ub[self.slices["T"]] = T_lo, T_hi
        lb[self.slices["params"]], ub[self.slices["params"]] = pb.param_bounds
        return lb, ub

    def typical(self) -> np.ndarray:
        """Typical magnitude of each z entry, for variable scaling in the NLP.

        Controls: the larger finite bound magnitude (1 if unbounded); θ and T: the
        horizon guess; parameters: |guess| or 1.  Strategy variables: 1.
        """
        pb = self.problem
        out = np.ones(self.n)
        lo, hi = pb.control_bounds
        mag = np.maximum(np.where(np.isfinite(lo), np.abs(lo), 0), np.where(np.isfinite(hi), np.abs(hi), 0))
        out[self.slices["sigma"]] = np.tile(np.where(mag > 0, mag, 1.0), self.n_nodes)
        out[self.slices["theta"]] = pb.T_guess
        out[self.slices["T"]] = pb.T_guess
        g = np.abs(pb.param_guess)
        out[self.slices["params"]] = np.where(g > 0, g, 1.0)
        return out

    # -- the map z -> (sigma, theta, params), symbolic or numeric -------------
    def split(self, z, T_fixed):
        """Return (sigma rows [n_nodes × r], theta [p], params) from z (SX or ndarray)."""
        p, r = self.grid.p, self.problem.r
        sig = z[self.slices["sigma"]]
        sigma = [sig[k * r:(k + 1) * r] for k in range(self.n_nodes)]
        if self.grid.time_scaling:
            theta = [z[self.slices["theta"]][k] for k in range(p)]
        elif self.problem.free_T:
            theta = [z[self.slices["T"]][0]] * p
        else:
            theta = [T_fixed] * p
        return sigma, theta, z[self.slices["params"]]

    def sigma_matrix(self, z: np.ndarray) -> np.ndarray:
        return np.asarray(z[self.slices["sigma"]], dtype=float).reshape(self.n_nodes, self.problem.r)

    def theta(self, z: np.ndarray) -> np.ndarray:
        _, theta, _ = self.split(np.asarray(z, dtype=float), self.problem.T_guess)
        return np.array(theta, dtype=float)

    def switching_times(self, z: np.ndarray) -> np.ndarray:
        """τ_0 = 0, τ_k = Σ_{i≤k} θ_i / p  (k = 1..p)."""
        return np.concatenate([[0.0], np.cumsum(self.theta(z)) / self.grid.p])

    def control_at(self, z: np.ndarray, t) -> np.ndarray:
        """Evaluate the parameterized control at times t (array), shape (len(t), r)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        tau = self.switching_times(z)
        sig = self.sigma_matrix(z)
        k = np.clip(np.searchsorted(tau, t, side="right") - 1, 0, self.grid.p - 1)
        if self.grid.family == "constant":
            return sig[k]
        width = np.where(tau[k + 1] > tau[k], tau[k + 1] - tau[k], 1.0)
        frac = np.clip((t - tau[k]) / width, 0.0, 1.0)[:, None]
        return (1 - frac) * sig[k] + frac * sig[k + 1]

    # -- initial guesses --------------------------------------------------------
    def initial_guess(self, control=None, extra=None, T=None) -> np.ndarray:
        """z0 from a constant control, a function u(t), an earlier Solution (re-gridded),
        or a full decision vector of this layout without the strategy block (an ndarray
        of length ``n_core``: σ, θ, T, params).

        Durations start equal (θ_k = T); parameters start at ``param_guess``.
        """
        from .solution import Solution

        pb, p = self.problem, self.grid.p
        if isinstance(control, np.ndarray) and control.ndim == 1 and control.size == self.n_core and self.n_core != pb.r:
            if not np.isfinite(control).all():
                raise ProblemError("guess: the decision vector contains NaN or inf; give finite numbers.")
            z = np.zeros(self.n)
            z[: self.n_core] = control
            if extra is not None:
                z[self.slices["extra"]] = extra
            lb, ub = self.bounds()
            return np.clip(z, lb, ub)
        z = np.zeros(self.n)
        T0 = pb.T_guess if T is None else float(T)
        params = pb.param_guess
        if isinstance(control, Solution):
            T0 = float(control.switching_times[-1])
            if control.problem_params is not None and len(control.problem_params) == len(params):
                params = np.asarray(control.problem_params, dtype=float)
            if self._same_layout(control):
                return self._from_same_grid(control, extra)
            control = control.control_function()
        lb, ub = self.bounds()
        nodes = self._node_times(T0)
        try:
            if control is None:
                heights = np.tile(np.clip(0.0, pb.control_bounds[0], pb.control_bounds[1]), (self.n_nodes, 1))
            elif callable(control):
                heights = np.array([np.broadcast_to(np.asarray(control(t), dtype=float), (pb.r,)) for t in nodes])
            else:
                heights = np.tile(np.broadcast_to(np.asarray(control, dtype=float), (pb.r,)), (self.n_nodes, 1))
        except (TypeError, ValueError, IndexError) as exc:
            raise ProblemError(
                f"guess: cannot be used ({type(exc).__name__}: {exc}); give a number, {pb.r} control value(s), a function "
                f"u(t) returning {pb.r} value(s), an earlier Solution, or a decision vector of length {self.n_core}."
            ) from exc
        if not np.isfinite(heights).all():
            raise ProblemError(f"guess: the initial control contains NaN or inf ({heights[~np.isfinite(heights)][:3].tolist()}); "
                               "give finite control values.")
        z[self.slices["sigma"]] = heights.reshape(-1)
        z[self.slices["theta"]] = T0
        z[self.slices["T"]] = T0
        z[self.slices["params"]] = params
        if extra is not None:
            z[self.slices["extra"]] = extra
        return np.clip(z, lb, ub)

    def _node_times(self, T0: float) -> np.ndarray:
        p = self.grid.p
        if self.grid.family == "linear":
            return np.linspace(0.0, T0, p + 1)
        return (np.arange(p) + 0.5) * T0 / p

    def _same_layout(self, sol) -> bool:
        n_core = self.slices["extra"].start
        return tuple(sol.grid_key) == self.grid.key() and sol.z.size - sol.n_extra == n_core

    def _from_same_grid(self, sol, extra) -> np.ndarray:
        n_core = self.slices["extra"].start
        z = np.zeros(self.n)
        z[:n_core] = sol.z[:n_core]
        if extra is not None:
            z[self.slices["extra"]] = extra
        lb, ub = self.bounds()
        return np.clip(z, lb, ub)

