"""Reproduce one example: solve it the way its kind requires and write the record.

A ``Problem`` goes through ``solve`` (its start pipeline), a ``DiscreteProblem`` through ``cpet.discrete.solve``, a ``MaxMin`` through
``maxmin.solve_maxmin`` with the example's plan.  The record is the JSON row of
``cpet reproduce`` (value, thesis and reference values, status, violation, seconds,
example-specific numbers).
"""

from __future__ import annotations

import time

from .errors import OptionsError

__all__ = ["reproduce", "record_from"]


def reproduce(example, p: int | None = None, strategy=None, nlp=None, callback=None, inner_check: str = "screened",
              formulation: str = "auto", **kw) -> tuple[dict, object]:
    """Solve ``example`` with its reproduction settings; return (record, Solution).

    ``p`` overrides the number of intervals (for a discrete example: its horizon keyword),
    ``strategy`` and ``nlp`` the solve settings, ``callback`` receives each outer step,
    ``inner_check`` and ``formulation`` are solve()'s (a ``Problem`` only: a discrete example has its
    own exact check and evaluator, a maxmin its own pipeline), and ``kw`` are factory keywords.
    """
    from .discrete import DiscreteProblem
    from .discrete import solve as solve_discrete
    from .maxmin import MaxMin, solve_maxmin
    from .solve import solve
    from .solution import Status

    if formulation != "auto" and (example.maxmin is not None or example.p_keyword is not None):
        raise OptionsError(f"formulation: example {example.name!r} is solved by its own pipeline (maxmin or discrete "
                           f"time), which has no formulation option; leave it at 'auto', got {formulation!r}.")
    if example.p_keyword is not None and p is not None:
        kw.setdefault(example.p_keyword, int(p))
    options = {**example.options, **kw}
    start = time.perf_counter()
    problem = example.problem(**kw)
    extra: dict = {}
    if isinstance(problem, MaxMin):
        run = solve_maxmin(problem, example.grid_for(p, options), example.maxmin(options), nlp or example.nlp, callback)
        sol = run.solution
        extra.update(run.record())
    elif isinstance(problem, DiscreteProblem):
        sol = solve_discrete(problem, strategy or example.strategy, nlp or example.nlp, callback=callback)
    else:
        sol = solve(problem, example.grid_for(p, options), strategy or example.strategy, nlp or example.nlp,
                    guess=example.guess, callback=callback, starts=example.starts, inner_check=inner_check,
                    formulation=formulation)
    if sol.starts:
        extra["starts"] = {s.label: {"value": s.cost, "success": s.status == "SUCCESS", "status": s.status,
                                     "max_violation": s.max_violation, "seconds": s.seconds} for s in sol.starts}
    if example.extra is not None and sol.status is not Status.INTERRUPTED:   # an interrupted run lacks them
        extra.update(example.extra(sol, **options))
    return record_from(example, sol, time.perf_counter() - start, extra, options), sol


def record_from(example, sol, seconds: float, extra: dict | None = None, options: dict | None = None) -> dict:
    """The reproduction record of one solved example (the JSON format of ``cpet reproduce``)."""
    options = options or {}
    return {
        "name": example.name,
        "sense": example.sense,
        "value": float(sol.cost),
        "thesis_value": example.thesis(**options),
        "reference_value": example.reference(**options),
        "reference_source": example.reference_source,
        "success": bool(sol.success),
        "status": sol.status.name,
        "max_violation": float(sol.max_violation),
        "terminal_error": float(sol.terminal_error),
        "solve_seconds": float(sol.timing.solve),
        "build_seconds": float(sol.timing.build),
        "total_seconds": float(seconds),
        "strategy": sol.strategy,
        "nlp": sol.nlp,
        "p": int(sol.grid.p if sol.grid is not None else sol.sigma.shape[0]),
        "source": example.source,
        "extra": extra or {},
    }
