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
    presolve_fixed_grid: bool = False   # warm-start time scaling from the equal-interval optimum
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
        from ..solution import Status
        from ..solve import solve
        from ..strategies import strategy_from

        grid = self.grid or ControlGrid()
        if p is not None:
            grid = ControlGrid(p=p, family=grid.family, time_scaling=grid.time_scaling, scheme=grid.scheme)
        start = time.perf_counter()
        problem, strategy, nlp = self.problem(**kw), strategy or self.strategy, nlp or self.nlp
        guess, extra, first = self.guess, {}, None
        if self.presolve_fixed_grid and grid.time_scaling:
            strat = strategy_from(strategy, problem)
            first = solve(problem, replace(grid, time_scaling=False), strat, nlp, guess=guess, callback=callback)
            extra["fixed_grid"] = {"value": first.cost, "success": first.success, "max_violation": first.max_violation,
                                   "seconds": first.timing["build"] + first.timing["solve"], "status": first.status.name}
            if first.status not in (Status.NUMERICAL, Status.INTERRUPTED):
                guess, strategy = first, strat.warm()
        sol = solve(problem, grid, strategy, nlp, guess=guess, callback=callback)
        if first is not None and first.success and (not sol.success or first.cost < sol.cost):
            # equal durations are a feasible point of the time-scaled problem: keep the better verified one
            extra["time_scaled"] = {"value": sol.cost, "success": sol.success, "status": sol.status.name,
                                    "message": sol.message, "max_violation": sol.max_violation}
            sol = first
        if self.extra is not None:
            extra.update(self.extra(sol))
        return record_from(self, sol, time.perf_counter() - start, extra), sol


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

