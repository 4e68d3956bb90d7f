"""The canonical functionals of a parameterized problem, as SX expressions.

Every functional has the canonical form (3.8)

    F_i = Φ_i(T, x(T), p, Q) ,   Q_j = ∫_0^T L_j(t, x, u, p) dt ,

where the integrals Q are extra states of the forward sweep.  A Strategy
adds its own integrands and outputs (smoothed constraint integrals, penalty
terms); numbers that change between its outer steps (ε, γ, δ) enter as the
symbol vector ``w``, never as constants, so changing them rebuilds nothing.
The strategy's own decision variables (ε of the exact penalty) are ``e``.

A strategy may also impose an expression of (t, x, u, p, w, e) at every point of the
sweep (``add_pointwise``): one NLP row per RK stage point and one at T, after the
outputs (``point_count``, ``bounds_g``, ``output_names`` give their number, bounds and names);
and an expression of (u, p, w, e) at every control node (``add_nodewise``: a continuous
constraint on the control alone, ``cpet.control_constraints``), after the pointwise rows.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from . import trace
from .grid import Layout
from .waypoints import waypoint_rows

__all__ = ["FunctionalSet", "Output"]


@dataclass
class Output:
    name: str
    expr: ca.SX
    lower: float
    upper: float


@dataclass
class FunctionalSet:
    """Symbols, integrands and outputs of one problem structure.

    ``outputs[0]`` is the objective; the rest are constraints lower ≤ F ≤ upper.
    """

    layout: Layout
    n_w: int = 0
    w_names: tuple[str, ...] = ()
    integrands: list = field(default_factory=list)
    integrand_names: list = field(default_factory=list)
    measures: list = field(default_factory=list)
    outputs: list = field(default_factory=list)
    pointwise: list = field(default_factory=list)
    nodewise: list = field(default_factory=list)

    def __post_init__(self):
        pb = self.layout.problem
        self.t = ca.SX.sym("t")
        self.x = ca.SX.sym("x", pb.n)
        self.u = ca.SX.sym("u", pb.r)
        self.p = ca.SX.sym("p", len(pb.params))
        self.w = ca.SX.sym("w", self.n_w)
        self.e = ca.SX.sym("e", self.layout.slices["extra"].stop - self.layout.slices["extra"].start)
        self.T = ca.SX.sym("T")
        self.xT = ca.SX.sym("xT", pb.n)
        self.target_names = tuple(pb.terminal)
        self.waypoint_rows = waypoint_rows(pb, self.layout.grid.time_scaling)
        n_wt = sum(kind == "state" for _, _, kind, _ in self.waypoint_rows)
        self.all_targets = ca.SX.sym("target", len(self.target_names) + n_wt)   # terminal, then waypoint values
        self.targets = self.all_targets[: len(self.target_names)]
        self.waypoint_targets = self.all_targets[len(self.target_names):]
        self.tw = ca.SX.sym("tw", len(pb.waypoints))          # t and x at each waypoint's switching time
        self.xw = ca.SX.sym("xw", pb.n, len(pb.waypoints))
        self.T_fixed = ca.SX.sym("T_fixed")
        self._q: list = []
        self.dynamics = trace.symbolic(pb.dynamics, self.point_args(), pb.n, "dynamics")

    # -- symbols a strategy writes with ----------------------------------------
    def point_args(self) -> tuple:
        """(t, x, u, p) symbols as a user function receives them (vectors as object arrays)."""
        return (self.t, trace.as_array(self.x), trace.as_array(self.u), trace.as_array(self.p))

    def terminal_args(self) -> tuple:
        """(T, x(T), p) symbols as a terminal function receives them."""
        return (self.T, trace.as_array(self.xT), trace.as_array(self.p))

    def integral(self, integrand: ca.SX, name: str, measure: str = "t") -> ca.SX:
        """Register an integral as an extra state of the sweep; return its symbol.

        ``measure="t"``: ∫_0^T integrand dt (= ∫_0^1 θ(s) integrand ds);
        ``measure="s"``: ∫_0^1 integrand ds in scaled time, as in Δ of (5.30).
        """
        if measure not in ("t", "s"):
            raise ValueError(f"measure: got {measure!r}; use 't' or 's'.")
        q = ca.SX.sym(f"Q_{name}")
        self.integrands.append(ca.SX(integrand))
        self.integrand_names.append(name)
        self.measures.append(measure)
        self._q.append(q)
        return q

    @property
    def Q(self) -> ca.SX:
        return ca.vertcat(*self._q) if self._q else ca.SX(0, 1)

    def add(self, name: str, expr, lower: float = 0.0, upper: float = 0.0) -> None:
        """Append the constraint lower ≤ expr ≤ upper named ``name``."""
        self.outputs.append(Output(name, ca.SX(expr), float(lower), float(upper)))

    def add_pointwise(self, name: str, expr, lower: float = -np.inf, upper: float = 0.0) -> None:
        """Append lower ≤ expr(t, x, u, p, w, e) ≤ upper at every point of the sweep.

        The points are the RK stage points of every step, in time order (stage i of a step at
        t_j + c_i h θ, its stage state and stage control, as the integrands see them), then the
        final time T with the control at T: ``point_count`` rows per expression, after the outputs.
        """
        self.pointwise.append(Output(name, ca.SX(expr), float(lower), float(upper)))

    def add_nodewise(self, name: str, expr, lower: float = -np.inf, upper: float = 0.0) -> None:
        """Append lower ≤ expr(u, p, w, e) ≤ upper at every control node σ_k (``node_count`` rows per
        expression, node by node, after the pointwise rows); ``expr`` must not depend on t or x."""
        expr = ca.SX(expr)
        if ca.depends_on(expr, ca.vertcat(self.t, self.x)):
            raise ValueError(f"add_nodewise: {name} depends on t or x; impose it with add_pointwise or an integral.")
        self.nodewise.append(Output(name, expr, float(lower), float(upper)))

    @property
    def node_count(self) -> int:
        """How many control nodes a nodewise expression is imposed at (0 without one)."""
        return self.layout.n_nodes if self.nodewise else 0

    @property
    def point_count(self) -> int:
        """How many points a pointwise expression is imposed at: N·stages + 1 (0 without one)."""
        if not self.pointwise:
            return 0
        from .integrate import tableau

        grid = self.layout.grid
        return grid.p * grid.steps * tableau(grid.scheme).stages + 1

    def set_objective(self, expr) -> None:
        """Make ``expr`` the objective (outputs[0]), replacing an earlier one."""
        obj = Output("objective", ca.SX(expr), -np.inf, np.inf)
        if self.outputs and self.outputs[0].name == "objective":
            self.outputs[0] = obj
        else:
            self.outputs.insert(0, obj)

    # -- the problem's own parts -----------------------------------------------
    def trace_point(self, fn, name: str) -> ca.SX:
        """A user function of (t, x, u, p) traced on this set's symbols (one value)."""
        return trace.symbolic(fn, self.point_args(), 1, name)

    def cost(self) -> ca.SX:
        """J = Φ0(T, x(T), p) + ∫ L0 dt (the user's cost)."""
        pb = self.layout.problem
        J = ca.SX(0)
        if pb.terminal_cost is not None:
            J = J + trace.symbolic(pb.terminal_cost, self.terminal_args(), 1, "terminal_cost")
        if pb.running_cost is not None:
            J = J + self.integral(self.trace_point(pb.running_cost, "running_cost"), "cost")
        return J

    def add_standard_constraints(self) -> None:
        """Terminal equalities, the horizon condition t(1) = T, and canonical constraints."""
        pb, grid = self.layout.problem, self.layout.grid
        for j, name in enumerate(self.target_names):
            self.add(f"terminal[{name}]", self.xT[pb.states.index(name)] - self.targets[j])
        if grid.time_scaling and pb.free_T:
            self.add("horizon", self.T, *pb.T_bounds)
        elif grid.time_scaling:
            self.add("horizon", self.T - self.T_fixed)
        self._add_waypoints()
        for c in pb.canonical:
            expr = ca.SX(0)
            if c.terminal is not None:
                expr = expr + trace.symbolic(c.terminal, self.terminal_args(), 1, f"canonical[{c.name}].terminal")
            if c.running is not None:
                expr = expr + self.integral(self.trace_point(c.running, f"canonical[{c.name}].running"), c.name)
            self.add(f"canonical[{c.name}]", expr, 0.0 if c.kind == "eq" else -np.inf, 0.0)

    def _add_waypoints(self) -> None:
        """τ_k = t_w, x_j(τ_k) = value and h(t_w, x(τ_k), p) = 0 of every waypoint (``cpet.waypoints``)."""
        pb, c = self.layout.problem, 0
        for j, name, kind, state in self.waypoint_rows:
            wp = pb.waypoints[j]
            if kind == "time":
                self.add(name, self.tw[j] - wp.t)
            elif kind == "state":
                self.add(name, self.xw[pb.states.index(state), j] - self.waypoint_targets[c])
                c += 1
            else:
                args = (wp.t, trace.as_array(self.xw[:, j]), trace.as_array(self.p))
                self.add(name, trace.symbolic(wp.fun, args, 1, f"waypoints[{wp.name}].fun"))

    def path_exprs(self) -> list[ca.SX]:
        """g_i(t, x, u, p) of every continuous constraint, as SX."""
        return [self.trace_point(g.fun, f"path[{g.name}]") for g in self.layout.problem.path]

    def data_vector(self, problem=None) -> np.ndarray:
        """The numeric data inputs: x0, fixed T, terminal targets."""
        pb = problem or self.layout.problem
        T_fixed = pb.T if not pb.free_T else pb.T_guess
        waypoint_values = [pb.waypoints[j].states[s] for j, _, kind, s in self.waypoint_rows if kind == "state"]
        return np.concatenate([pb.x0, [T_fixed], [pb.terminal[k] for k in self.target_names], waypoint_values])

    @property
    def time_rows(self) -> set[str]:
        """Constraints on the switching times (the horizon, each waypoint's τ_k = t_w): kept exact
        by every strategy, never penalized."""
        return {"horizon", *(name for _, name, kind, _ in self.waypoint_rows if kind == "time")}

    @property
    def n_data(self) -> int:
        """Length of the data vector: x0, fixed T, terminal targets, waypoint values."""
        return self.layout.problem.n + 1 + self.all_targets.numel()

    @property
    def bounds_g(self) -> tuple[np.ndarray, np.ndarray]:
        outs, k, m = self.outputs[1:], self.point_count, self.node_count
        lower = np.concatenate([[o.lower for o in outs], np.tile([o.lower for o in self.pointwise], k),
                                np.tile([o.lower for o in self.nodewise], m)])
        upper = np.concatenate([[o.upper for o in outs], np.tile([o.upper for o in self.pointwise], k),
                                np.tile([o.upper for o in self.nodewise], m)])
        return lower, upper

    @property
    def output_names(self) -> list[str]:
        """The names of F's entries: the outputs, then ``name@j`` of pointwise expression ``name`` at point j,
        then ``name@node k`` of nodewise expression ``name`` at control node k."""
        return ([o.name for o in self.outputs]
                + [f"{o.name}@{j}" for j in range(self.point_count) for o in self.pointwise]
                + [f"{o.name}@node {k}" for k in range(self.node_count) for o in self.nodewise])
