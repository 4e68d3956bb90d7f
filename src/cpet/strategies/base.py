"""The Strategy interface, the worst-violation helper, and the Direct strategy.

A strategy builds the problem's functionals (which may add smoothed
constraint integrals or penalty terms) and runs the outer continuation loop,
one NLP solve per outer step, recording each step.  ``Direct`` is the
strategy for problems without continuous inequality constraints: one NLP
with the cost, the terminal equalities and the canonical constraints.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import ProblemError
from ..functionals import FunctionalSet
from ..solution import Status
from .defect import correct_terminal_targets

__all__ = ["Strategy", "Direct", "strategy_from", "judge", "worst_constraint", "number", "budget"]


def number(owner: str, name: str, value, ok=lambda v: v > 0, rule: str = "give a finite number > 0") -> float:
    """A strategy parameter as a float, or a ProblemError naming ``owner.name`` and the rule."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not (np.isfinite(v) and ok(v)):
        raise ProblemError(f"{owner}.{name}: got {value!r}; {rule}.")
    return v


def budget(owner: str, value) -> int:
    """The outer-step budget max_outer: an integer ≥ 1."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ProblemError(f"{owner}.max_outer: got {value!r}; give an integer ≥ 1 (the outer-step budget).")
    return int(value)


class Strategy:
    """Base class.  Subclasses set ``name`` and implement ``functionals`` and ``run``."""

    name = "strategy"
    n_extra = 0

    def functionals(self, layout) -> FunctionalSet:  # pragma: no cover - interface
        raise NotImplementedError

    def extra_bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lower, upper, initial guess) of the strategy's own decision variables."""
        return np.zeros(0), np.zeros(0), np.zeros(0)

    def run(self, run) -> tuple:  # pragma: no cover - interface
        """Run the outer loop; return (z, w, Status, message)."""
        raise NotImplementedError

    def warm(self) -> "Strategy":
        """The same strategy for a warm start from a good solution (tight starting parameters).

        A continuation that restarts from loose parameters (large ε, small penalty)
        first pulls a good initial point away from the constraint boundary and
        can settle in a worse local minimum; observed on Example 5.3 (46.9 instead of 45.7).
        """
        return self

    def settings(self) -> dict:
        return {k: v for k, v in vars(self).items() if not k.startswith("_")}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.settings().items())
        return f"{type(self).__name__}({args})"


def base_functionals(layout, n_w: int = 0, w_names=()) -> tuple[FunctionalSet, object]:
    """A FunctionalSet with the standard constraints added, and the user's cost J."""
    fs = FunctionalSet(layout, n_w=n_w, w_names=tuple(w_names))
    J = fs.cost()
    fs.add_standard_constraints()
    return fs, J


class Direct(Strategy):
    """No continuous inequality constraints: a single NLP solve."""

    name = "direct"

    def functionals(self, layout) -> FunctionalSet:
        if layout.problem.path:
            names = [g.name for g in layout.problem.path]
            raise ProblemError(
                f"strategy: the problem has continuous constraints {names}; 'direct' ignores none of them. "
                "Use strategy='exact-penalty', 'penalty' or 'transcription'."
            )
        fs, J = base_functionals(layout)
        fs.set_objective(J)
        return fs

    def run(self, run) -> tuple:
        res = run.solve_nlp(np.zeros(0), run.z0)
        ver = run.verify(res.z)
        run.record(step=1, cost=res.f, violation=ver["max_violation"], nit=res.nit, nlp_status=res.status)
        status, message = judge(res, ver, run.tol)
        return res.z, np.zeros(0), status, message


class Margins:
    """Tightenings η_i ≥ 0 of the continuous constraints, g_i + η_i ≤ 0 inside the NLP.

    The NLP sees g only at the RK stage points; verify() sees it on a dense
    grid.  When verify() finds g_i > tol while the solver's own step-point
    values are below it, the violation lies *between* grid points and no
    penalty or transcription parameter can remove it: η_i is raised by 1.5×
    the gap instead, so the constraint is met at every instant.  A margin whose
    last raise did not cut the violation by 10 % is not raised again (the outer
    loop then applies its own update instead of repeating a useless step).
    """

    def __init__(self, problem, offset: int):
        self.names = [g.name for g in problem.path]
        self.offset = offset
        self.eta = np.zeros(len(self.names))
        self._after_raise: dict[str, float] = {}   # violation when η_i was last raised
        self._relaxed: set[str] = set()            # margins lowered once already (relax)

    def exprs(self, fs) -> list:
        """g_i + η_i, with η_i the strategy inputs w[offset + i]."""
        return [g + fs.w[self.offset + i] for i, g in enumerate(fs.path_exprs())]

    def raise_for(self, run, z, w, ver) -> bool:
        """Raise η where a violation is between grid points; True if any was raised."""
        _, _, G = run.evaluator.trajectory(z, w)
        raised = False
        for i, name in enumerate(self.names):
            v = ver["constraints"].get(name, {}).get("max", -np.inf)
            on_grid = float(np.max(G[i])) if G.size else -np.inf  # the user's g at the step points
            stalled = name in self._after_raise and v > 0.9 * self._after_raise[name]
            if v > run.tol and on_grid < v - 0.5 * run.tol and on_grid <= 0.5 * v and not stalled:
                self.eta[i] += 1.5 * (v - on_grid)
                self._after_raise[name] = v
                raised = True
        return raised

    def relax(self, run, ver) -> bool:
        """Lower, once per constraint, a margin that a verified solution shows too wide.

        η_i is raised by 1.5× the gap it has to cover.  When the verified solution still
        keeps g_i ≤ −s with a slack s > max(10 tol, η_i/4) on the dense grid, that share of
        η_i only costs optimality: η_i ← max(η_i − 0.9 s, 0), and the NLP is solved again
        (measured on robot-two-obstacles, epigraph form, p = 40: η = 0.0132 cost 2.8 % of δ).
        Returns True if any margin was lowered.
        """
        relaxed = False
        for i, name in enumerate(self.names):
            slack = -ver["constraints"].get(name, {}).get("max", np.inf)
            if self.eta[i] > 0 and name not in self._relaxed and slack > max(10 * run.tol, 0.25 * self.eta[i]):
                self.eta[i] = max(self.eta[i] - 0.9 * slack, 0.0)
                self._relaxed.add(name)
                relaxed = True
        return relaxed


class ContinuationStrategy(Strategy):
    """The outer loop shared by transcription, penalty and exact penalty.

    Subclasses keep their parameters in a ``state`` dict and implement
    ``start()``, ``w(state)``, ``refine(state)`` (after a verified solve; return
    False when finished) and ``tighten(state, ver)`` (after a violated one;
    return False when the budget is exhausted).  Violations between grid
    points raise the constraint margins instead (see Margins), and terminal errors that are
    the RK grid's discretization error shift the NLP's targets (``defect``).  When two failed
    NLP solves in a row leave the violation uncut before any step verified
    feasible (converged or not), one outer step is a least-violation phase (see
    ``least_violation``); a problem that stays
    violated ends with status infeasible at the least violation reached (the
    iterate returned, its worst constraint and time named in the message).
    """

    max_outer = 30
    max_retries = 2

    def run(self, run):
        state, z, best, retries = self.start(run), run.z0, None, 0
        least, stuck, phased = None, None, False   # least violation reached; last failed NLP's violation
        seen_feasible = False                      # some step verified feasible: no least-violation phase
        for _ in range(self.max_outer):
            w = self.w(state)
            if stuck is not None and stuck[1] and not (phased or seen_feasible):
                phased = True
                res, ver = least_violation(run, w, z)
                run.record(**self.row(state, res), cost=ver["cost"], objective=res.f, violation=ver["max_violation"],
                           nit=res.nit, nlp_status=res.status, action="least-violation")
                if classify(run, res, ver) == "stop":
                    status, message = judge(res, ver, run.tol)
                    return (best[0], best[1], status, message + "; the last verified iterate is kept") if best \
                        else (res.z, w, status, message)
                least = _less(least, res.z, w, ver)
                if ver["max_violation"] > max(run.tol, 0.1 * stuck[0]):
                    break                     # the violation cannot be cut (locally): infeasible
                z, stuck = res.z, None        # feasible or nearly: go on from the restored point
                continue
            z = self.adjust_start(state, run, z)
            res = run.solve_nlp(w, z, **self.nlp_kwargs(state, run))
            ver = run.verify(res.z)
            action = classify(run, res, ver)
            run.record(**self.row(state, res), cost=ver["cost"], objective=res.f, violation=ver["max_violation"],
                       nit=res.nit, nlp_status=res.status, action=action)
            if action == "stop":
                status, message = judge(res, ver, run.tol)
                if best is not None:
                    return best[0], best[1], status, message + "; the last verified iterate is kept"
                return res.z, w, status, message
            z = res.z
            seen_feasible = seen_feasible or action in ("accept", "retry")
            if action == "retry" and retries < self.max_retries:
                retries += 1
                continue
            retries = 0
            if action == "violated":
                least = _less(least, res.z, w, ver)
                if not res.success:           # two failed NLP solves in a row, the violation not cut by 10 %
                    v = ver["max_violation"]
                    stuck = (v, stuck is not None and v > 0.9 * stuck[0])
                else:
                    stuck = None
            else:
                stuck = None
            if action in ("accept", "retry"):
                note = "" if action == "accept" else f" (NLP: {res.message})"
                best = (res.z, w, Status.SUCCESS, f"verified feasible, max violation {ver['max_violation']:.2e}{note}")
                run.best = (res.z, w)
                if self._margins.relax(run, ver):
                    continue                  # a margin wider than the gap it covers: solve again
                if not self.refine(state):
                    break
            elif correct_terminal_targets(run, res.z, w, ver):
                continue                      # the RK grid's own terminal error: resume, parameters unchanged
            elif not self._margins.raise_for(run, res.z, w, ver) and not self.tighten(state, ver):
                break
        if best is not None:
            return best
        z, w, ver = least if least is not None else (res.z, w, ver)
        if ver["max_violation"] <= run.tol:   # e.g. the least-violation phase's point, never solved optimally
            return z, w, Status.MAX_ITER, (f"verified feasible (max violation {ver['max_violation']:.2e}), but the "
                                           f"outer budget ended after {len(run.rows)} steps before an optimal solve")
        name, v, t = worst_constraint(ver)
        return z, w, Status.INFEASIBLE, (f"{name} still violated by {v:.3g} at t = {t:.6g} after {len(run.rows)} outer "
                                         "steps (the least violation reached)")

    def nlp_kwargs(self, state, run) -> dict:
        return {}

    def adjust_start(self, state, run, z):
        return z

    def row(self, state, res) -> dict:
        return {k: v for k, v in state.items() if isinstance(v, float)}


def _less(least, z, w, ver):
    """The (z, w, verify report) of least maximum violation: ``least`` or the new one."""
    if least is None or ver["max_violation"] < least[2]["max_violation"]:
        return (z, w, ver)
    return least


def least_violation(run, w, z0):
    """The least-violation phase: minimize the constraint violation only, from ``z0``.

    When the NLP stalls on a violated point (two failed solves in a row that do
    not cut the violation) and no step has verified feasible yet, the problem
    may admit no feasible control at all.
    This phase minimizes

        V = Σ_i ∫_0^1 max{0, g_i}² ds + Σ_j (violation of terminal/canonical constraint j)²

    over the same decision vector, with only the horizon condition Σθ/p = T kept
    as a constraint (the exact penalty's Δ and Δ1, (5.30), (5.32), without the cost).
    When it cannot cut the maximum violation below a tenth of the stalled one
    (nor below tol), its minimizer is a point of least violation: the outer loop
    stops with status infeasible and reports it.  Otherwise the continuation goes
    on from the restored point (the squared violation is flat near zero, so a
    feasible problem may be left violated by ~1e-4 here; the next step removes it).
    Returns (NLPResult, verify report).
    """
    from ..evaluate import Evaluator
    from ..nlp import NLP

    ev = getattr(run, "_least_violation_evaluator", None)
    if ev is None:
        fs = FunctionalSet(run.layout)
        fs.add_standard_constraints()
        V = ca.SX(0)
        for g, expr in zip(run.problem.path, fs.path_exprs()):
            V = V + fs.integral(ca.fmax(0, expr) ** 2, f"V[{g.name}]", measure="s")
        kept = []
        for out in fs.outputs:
            if out.name == "horizon":
                kept.append(out)
                continue
            if np.isfinite(out.upper):
                V = V + ca.fmax(0, out.expr - out.upper) ** 2
            if np.isfinite(out.lower):
                V = V + ca.fmax(0, out.lower - out.expr) ** 2
        fs.outputs = kept
        fs.set_objective(V)
        ev = run._least_violation_evaluator = Evaluator(fs)
    lbg, ubg = ev.fs.bounds_g
    nlp = NLP(ev, np.zeros(0), np.asarray(z0, dtype=float), run.lbz, run.ubz, lbg, ubg, scale=run.layout.typical())
    res = run.backend.solve(nlp)
    run.nit += res.nit
    return res, run.verify(res.z)


def classify(run, res, ver) -> str:
    """What an outer loop should do after one NLP solve.

    "stop" (interrupted or numerical failure), "accept" (converged and verified
    feasible), "retry" (feasible but the NLP stopped early), "violated".
    """
    if res.status in ("interrupted", "numerical") or not ver.get("ok", True):
        return "stop"
    feasible = ver["max_violation"] <= run.tol
    if feasible:
        return "accept" if res.success else "retry"
    return "violated"


def curable_violations(ver: dict, names) -> list[int]:
    """Indices of the constraints ``names`` that verify() found violated, except terminal residuals.

    When a terminal target sits on a state bound (crane: x4(1) = 2.5 with x4 ≤ 2.5) and the NLP
    stopped before its equality constraints converged, the bound's worst violation is at t = T
    and equals the terminal residual; a heavier penalty (γ) cannot cure it, it only forces the
    state off the bound *before* T and makes the NLP harder.  Such constraints are left out.
    """
    terminal = max((abs(e) for e in ver.get("terminal_errors", {}).values()), default=0.0)
    T = ver.get("T", np.nan)
    out = []
    for i, name in enumerate(names):
        c = ver["constraints"].get(name, {})
        v = c.get("max", 0)
        at_end = abs(c.get("t", np.nan) - T) <= 1e-9 * max(1.0, abs(T))
        if v > 0 and not (at_end and v <= terminal * (1 + 1e-6) + 1e-15):
            out.append(i)
    return out


def worst_constraint(ver: dict) -> tuple[str, float, float]:
    """(name, violation, t) of the most violated item in a verify() report."""
    items = [(name, c["max"], c["t"]) for name, c in ver.get("constraints", {}).items()]
    items += [(f"terminal[{k}]", abs(v), ver.get("T", np.nan)) for k, v in ver.get("terminal_errors", {}).items()]
    items.append(("horizon", ver.get("horizon_violation", 0.0), ver.get("T", np.nan)))
    return max(items, key=lambda it: it[1], default=("none", 0.0, np.nan))


def judge(res, ver: dict, tol: float) -> tuple[Status, str]:
    """The Status of one NLP result given its verify() report."""
    if res.status == "interrupted":
        return Status.INTERRUPTED, res.message
    if res.status == "numerical":
        return Status.NUMERICAL, res.message
    if not ver.get("ok", True):
        return Status.NUMERICAL, ver.get("message", "re-simulation failed")
    feasible = ver["max_violation"] <= tol
    if res.success and feasible:
        return Status.SUCCESS, f"{res.message}; max violation {ver['max_violation']:.2e}"
    if res.success:
        name, v, t = worst_constraint(ver)
        return Status.VERIFY_FAILED, f"{name} violated by {v:.3g} at t = {t:.6g} (tolerance {tol:g})"
    if res.status == "max_iter":
        return Status.MAX_ITER, res.message
    return Status.NLP_FAILED, res.message


def strategy_from(value, problem=None) -> Strategy:
    """Resolve a name, a class or an instance; None picks the default for the problem."""
    from . import table

    if value is None:
        value = "exact-penalty" if (problem is not None and problem.path) else "direct"
    if isinstance(value, Strategy):
        return value
    if isinstance(value, type) and issubclass(value, Strategy):
        return value()
    if isinstance(value, str):
        tab = table()
        try:
            return tab[value.lower()]()
        except KeyError:
            raise ProblemError(f"strategy: unknown strategy {value!r}; use one of {sorted(tab)}.") from None
    raise ProblemError(f"strategy: {value!r} is not a strategy; give a name such as 'direct' or a Strategy.")
