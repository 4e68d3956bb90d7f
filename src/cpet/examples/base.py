"""The Example record and the standard reproduction of one example."""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable

from ..errors import ProblemError
from ..grid import ControlGrid

__all__ = ["Example", "record_from"]


@dataclass(frozen=True)
class Example:
    """One reproducible example.

    ``factory(**kw)`` builds the Problem; ``grid`` and ``strategy`` are the
    reproduction's defaults; ``runner`` replaces the standard solve for
    examples that are not a single ``solve`` (maxmin, discrete, PID).
    """

    name: str
    summary: str
    source: str
    factory: Callable[..., Any]
    thesis_value: float | None = None
    reference_value: float | Callable[[], float] | None = None   # a callable is computed on demand
    reference_source: str = ""
    sense: str = "min"
    grid: ControlGrid | None = None
    strategy: Any = None
    nlp: str = "slsqp"
    guess: Any = None
    fast: bool = True
    presolve_fixed_grid: bool = False   # also try time scaling warm-started from the equal-interval optimum
    runner: Callable | None = None
    extra: Callable | None = None   # (solution) -> dict of example-specific numbers
    options: dict = field(default_factory=dict)  # factory keyword defaults for the reproduction

    def reference(self) -> float | None:
        """The independent reference value (computed on demand when it is a callable)."""
        ref = self.reference_value
        return float(ref()) if callable(ref) else ref

    def problem(self, **kw):
        """Build the Problem; unknown keyword arguments are a ProblemError naming them."""
        import inspect

        allowed = set(inspect.signature(self.factory).parameters)
        unknown = set(kw) - allowed
        if unknown:
            raise ProblemError(f"{self.name}: unknown argument(s) {sorted(unknown)}; it takes {sorted(allowed)}.")
        return self.factory(**{**self.options, **kw})

    def reproduce(self, p: int | None = None, strategy=None, nlp=None, callback=None, **kw) -> tuple[dict, Any]:
        """Solve with the reproduction defaults; return (record, Solution).

        ``callback`` receives each outer step's row (passed to runners that accept it).
        """
        if self.runner is not None:
            import inspect

            params = inspect.signature(self.runner).parameters
            if callback is not None and "callback" in params:
                kw["callback"] = callback
            return self.runner(self, p=p, strategy=strategy, nlp=nlp, **kw)
        from ..solve import solve

        grid = self.grid or ControlGrid()
        if p is not None:
            grid = ControlGrid(p=p, family=grid.family, time_scaling=grid.time_scaling, scheme=grid.scheme)
        start = time.perf_counter()
        problem, strategy, nlp = self.problem(**kw), strategy or self.strategy, nlp or self.nlp
        extra: dict = {}
        sol = solve(problem, grid, strategy, nlp, guess=self.guess, callback=callback)
        if self.presolve_fixed_grid and grid.time_scaling:
            sol = self._best_with_presolve(problem, grid, strategy, nlp, callback, sol, extra)
        if self.extra is not None:
            extra.update(self.extra(sol))
        return record_from(self, sol, time.perf_counter() - start, extra), sol

    def _best_with_presolve(self, problem, grid, strategy, nlp, callback, cold, extra):
        """Also solve on equal intervals, warm-start time scaling from it (``Strategy.warm``), and
        keep the best verified of: cold time-scaled, warm time-scaled, equal intervals (a feasible
        point of the time-scaled problem).  Every candidate is recorded in ``extra["starts"]``."""
        from ..solution import Status
        from ..solve import solve
        from ..strategies import strategy_from

        strat = strategy_from(strategy, problem)
        fixed = solve(problem, replace(grid, time_scaling=False), strat, nlp, guess=self.guess, callback=callback)
        candidates = {"cold": cold, "fixed_grid": fixed}
        if fixed.status not in (Status.NUMERICAL, Status.INTERRUPTED):
            candidates["warm"] = solve(problem, grid, strat.warm(), nlp, guess=fixed, callback=callback)
        extra["starts"] = {k: {"value": c.cost, "success": c.success, "status": c.status.name,
                               "max_violation": c.max_violation, "seconds": c.timing["build"] + c.timing["solve"]}
                           for k, c in candidates.items()}
        verified = [c for c in candidates.values() if c.success]
        return min(verified, key=lambda c: c.cost) if verified else cold


def record_from(example: Example, sol, seconds: float, extra: dict | None = None, value: float | None = None) -> dict:
    """The reproduction record of one solved example (the JSON format of ``cpet reproduce``)."""
    return {
        "name": example.name,
        "sense": example.sense,
        "value": float(sol.cost if value is None else value),
        "thesis_value": example.thesis_value,
        "reference_value": example.reference(),
        "reference_source": example.reference_source,
        "success": bool(sol.success),
        "status": sol.status.name,
        "max_violation": float(sol.max_violation),
        "terminal_error": float(sol.terminal_error),
        "solve_seconds": float(sol.timing.get("solve", 0.0)),
        "build_seconds": float(sol.timing.get("build", 0.0)),
        "total_seconds": float(seconds),
        "strategy": sol.strategy,
        "nlp": sol.nlp,
        "p": int(sol.grid["p"]),
        "source": example.source,
        "extra": extra or {},
    }

