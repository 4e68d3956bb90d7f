"""The maxmin start pipeline: Algorithm 3.1 from several starts, the epigraph form as a check.

Both methods are local: the bisection's answer depends on its start and on the path
of its auxiliary solves.  Two pipelines (``MaxminPlan.method``):

* ``"bisection"``: ``solve_maxmin`` runs the bisection from every start of a
  :class:`MaxminPlan`, keeps the best verified δ, solves the epigraph form from the same
  start and warm from the best bisection's control (on an RK grid ``epigraph_refine`` times
  finer), and resumes the bisection from the epigraph's control when that verified a larger
  δ (``resume_if_beaten``).
* ``"epigraph-first"``: the epigraph form at the grid points (``grid_epigraph``: IPOPT, exact
  Hessian) from every start; the control with the largest verified δ solved again on an RK grid
  ``epigraph_refine`` times finer (kept when it verifies a larger δ); then Algorithm 3.1 from it,
  on that grid, its first bracket narrow around that δ (``confirm_bisection``): the reported δ
  and bracket are the bisection's.  When that bisection does not succeed, the ``"bisection"``
  pipeline runs.

What each part reached is returned in a :class:`MaxminRun`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any

from .. import interrupts
from ..errors import OptionsError
from ..grid import ControlGrid
from ..solution import Status
from .bisection import ViolationAvoidance, bisection, confirm_bisection, resume_if_beaten
from .epigraph import epigraph
from .grid_epigraph import grid_epigraph
from .problem import MaxMin

__all__ = ["MaxminPlan", "MaxminRun", "solve_maxmin", "METHODS"]

METHODS = ("bisection", "epigraph-first")


@dataclass(frozen=True)
class MaxminPlan:
    """How a maxmin is solved: the starts, Algorithm 3.1's settings, the epigraph checks.

    Parameters
    ----------
    starts : (label, guess) pairs, each a start of the bisection.
    bisection : settings of ViolationAvoidance (Algorithm 3.1).
    tol : verify()'s feasibility tolerance for the hard constraints.
    epigraph_each_start : also solve the epigraph form from every start (else from the best one).
    epigraph_refine : RK steps of the warm epigraph (and the resumed bisection), as a multiple
        of the grid's.  The epigraph NLP sees the clearances only at the RK stage points, the
        bisection's Ψ on the dense grid; measured on robot-two-obstacles, p = 40: with 10 steps
        per interval the dense-grid clearance lies up to 0.0086 below the grid's, with 40 steps 0.00075.
    method : "bisection" or "epigraph-first" (module docstring; ``epigraph_each_start`` is the
        former's).
    """

    starts: tuple
    bisection: dict = field(default_factory=dict)
    tol: float = 1e-6
    epigraph_each_start: bool = False
    epigraph_refine: int = 1
    method: str = "bisection"

    def __post_init__(self):
        if self.method not in METHODS:
            raise OptionsError(f"MaxminPlan.method: got {self.method!r}; use one of {', '.join(map(repr, METHODS))}.")

    def strategy(self) -> ViolationAvoidance:
        """The ViolationAvoidance of this plan's bisection settings."""
        return ViolationAvoidance(**self.bisection)


@dataclass(frozen=True)
class MaxminRun:
    """What ``solve_maxmin`` reached: the reported bisection Solution and every part's numbers."""

    solution: Any
    starts: tuple            # one dict per start: guess label, δ, status, violation, CPU seconds
    epigraph_same_start: Any
    epigraph_warm: Any
    resumed: dict
    method: str = "bisection"

    def record(self) -> dict:
        """The example-specific numbers of a reproduction record."""
        if self.method == "epigraph-first":
            return self._grid_record()
        b, e, w = self.solution, self.epigraph_same_start, self.epigraph_warm
        out = {"starts": list(self.starts), **self.resumed, "epigraph_same_start": e.cost,
               "epigraph_status": e.status.name, "epigraph_message": e.message, "epigraph_warm": w.cost,
               "epigraph_warm_status": w.status.name, "epigraph_warm_message": w.message,
               "agreement_rel_same_start": abs(b.cost - e.cost) / max(abs(b.cost), 1e-12),
               "agreement_rel_warm": abs(b.cost - w.cost) / max(abs(b.cost), 1e-12)}
        return {**out, **self._clearance_fields()}

    def _grid_record(self) -> dict:
        """The record of the epigraph-first pipeline: ``epigraph_same_start`` and ``epigraph_warm`` are
        the grid epigraph's verified δ from the start the bisection was confirmed from, ``epigraph_best``
        the largest over the starts."""
        b, g = self.solution, self.epigraph_same_start
        agree = abs(b.cost - g.delta) / max(abs(b.cost), 1e-12)
        out = {"method": self.method, "starts": list(self.starts), **self.resumed, "epigraph_same_start": g.delta,
               "epigraph_status": "SUCCESS" if g.success else "FAILED", "epigraph_message": f"IPOPT: {g.ipopt}",
               "epigraph_warm": g.delta, "epigraph_warm_status": "SUCCESS" if g.success else "FAILED",
               "agreement_rel_same_start": agree, "agreement_rel_warm": agree}
        return {**out, **self._clearance_fields()}

    def _clearance_fields(self) -> dict:
        """The record's fields both pipelines share: the reported control's minimum clearances and T, and
        the best successful epigraph δ over the starts with its agreement."""
        b = self.solution
        good = [s["epigraph"] for s in self.starts if s.get("epigraph_status") == "SUCCESS"]
        out = {"min_clearance": {k: {"min": v[0], "t": v[1]} for k, v in b.maxmin.min_clearance.items()},
               "T": float(b.switching_times[-1])}
        if good:
            out["epigraph_best"] = max(good)
            out["agreement_rel_best"] = abs(b.cost - max(good)) / max(abs(b.cost), 1e-12)
        return out


def solve_maxmin(mm: MaxMin, grid: ControlGrid, plan: MaxminPlan, nlp="slsqp", callback=None) -> MaxminRun:
    """Run ``plan`` on ``mm`` (module docstring); the reported Solution is the best verified bisection.

    When no start succeeds, the first start's bisection is reported (with its status).
    """
    runs, found = [], []
    with interrupts.guard():
        try:
            with interrupts.surfaced():
                return _solve_maxmin(mm, grid, plan, nlp, callback, runs, found)
        except KeyboardInterrupt:
            if not found:
                raise
            return _interrupted_run(found, runs)


def _interrupted_run(found: list, runs: list) -> MaxminRun:
    """After a Ctrl-C: the best verified bisection so far (else the last Solution), INTERRUPTED."""
    ok = [s for kind, s in found if kind == "bisection" and s.success]
    best = max(ok, key=lambda s: s.cost) if ok else found[-1][1]
    if best.status is not Status.INTERRUPTED:
        best = replace(best, status=Status.INTERRUPTED,
                       message="interrupted by the user; the best verified bisection so far is kept")
    return MaxminRun(best, tuple(runs), best, best, {})


def _solve_maxmin(mm, grid, plan, nlp, callback, runs: list, found: list) -> MaxminRun:
    """solve_maxmin's steps; each Solution is appended to ``found`` as it ends, and an interrupted one
    raises KeyboardInterrupt for solve_maxmin to report."""
    def kept(kind, sol):
        found.append((kind, sol))
        if sol.status is Status.INTERRUPTED or interrupts.requested():
            raise KeyboardInterrupt
        return sol

    kw = {"tol": plan.tol} if callback is None else {"tol": plan.tol, "callback": callback}
    if plan.method == "epigraph-first":
        run = _epigraph_first(mm, grid, plan, nlp, kw, runs, kept)
        if run is not None:
            return run
        runs.clear()
    results = []
    for label, guess in plan.starts:
        t0 = time.process_time()
        b = kept("bisection", bisection(mm, grid, plan.strategy(), nlp, guess=guess, **kw))
        t1 = time.process_time()
        row = {"guess": label, "bisection": b.cost, "status": b.status.name, "max_violation": b.max_violation,
               "steps": len(b.outer), "cpu": t1 - t0}
        e = None
        if plan.epigraph_each_start:
            e = kept("epigraph", epigraph(mm, grid, None, nlp, guess=guess, **kw))
            row.update(epigraph=e.cost, epigraph_status=e.status.name, epigraph_violation=e.max_violation,
                       epigraph_cpu=time.process_time() - t1)
        runs.append(row)
        results.append((guess, b, e))
    ok = [r for r in results if r[1].success]
    guess, b, e = max(ok, key=lambda r: r[1].cost) if ok else results[0]   # the first maximal δ, as max() keeps
    if e is None:
        e = kept("epigraph", epigraph(mm, grid, None, nlp, guess=guess, **kw))
    fine = replace(grid, steps=plan.epigraph_refine * grid.steps)
    n_core = grid.layout(mm.auxiliary()).n_core
    from ..strategies import ExactPenalty

    w = kept("epigraph", epigraph(mm, fine, ExactPenalty().warm(), nlp, guess=b.z[:n_core], delta_guess=b.cost, **kw))
    b, resumed = resume_if_beaten(mm, fine, b, w, plan.strategy(), nlp, **kw)
    kept("bisection", b)
    return MaxminRun(b, tuple(runs), e, w, resumed)


def _epigraph_first(mm, grid, plan, nlp, kw, runs: list, kept) -> MaxminRun | None:
    """The grid epigraph from every start, Algorithm 3.1 confirmed around the best verified δ;
    None when no start verified or the bisection around it did not succeed."""
    found = []
    for label, guess in plan.starts:
        t0 = time.process_time()
        try:
            with interrupts.surfaced():         # a Ctrl-C that CasADi turned into another error while building
                g = grid_epigraph(mm, grid, guess, tol=plan.tol)
        except KeyboardInterrupt:
            _keep_interrupted(mm, grid, plan, nlp, kw, kept, guess)
            raise
        runs.append({"guess": label, "epigraph": g.delta, "epigraph_status": "SUCCESS" if g.success else "FAILED",
                     "epigraph_violation": g.hard, "epigraph_ipopt": g.ipopt, "epigraph_iterations": g.iterations,
                     "epigraph_rounds": g.rounds, "epigraph_cpu": time.process_time() - t0})
        found.append((len(runs) - 1, g))
    ok = [f for f in found if f[1].success]
    if not ok:
        return None
    i, g = max(ok, key=lambda f: f[1].delta)
    extra, confirm_grid = {}, grid
    if plan.epigraph_refine > 1:          # the best control again on a finer RK grid: its points lie closer
        t0 = time.process_time()
        fine = replace(grid, steps=plan.epigraph_refine * grid.steps)
        try:
            with interrupts.surfaced():
                g2 = grid_epigraph(mm, fine, g.z, tol=plan.tol, warm=True)
        except KeyboardInterrupt:
            _keep_interrupted(mm, grid, plan, nlp, kw, kept, g.z)
            raise
        extra = {"epigraph_refined": g2.delta, "epigraph_refined_status": "SUCCESS" if g2.success else "FAILED",
                 "epigraph_refined_cpu": time.process_time() - t0}
        if g2.success and g2.delta > g.delta:
            g, confirm_grid = g2, fine
    t0 = time.process_time()
    b = kept("bisection", confirm_bisection(mm, confirm_grid, g.z, g.delta, plan.strategy(), nlp, **kw))
    runs[i].update(bisection=b.cost, status=b.status.name, max_violation=b.max_violation, steps=len(b.outer),
                   cpu=time.process_time() - t0)
    if not b.success:
        return None
    return MaxminRun(b, tuple(runs), g, g, {"bisection_starts": float(b.cost), **extra}, method="epigraph-first")


def _keep_interrupted(mm, grid, plan, nlp, kw, kept, guess) -> None:
    """A Ctrl-C inside a grid epigraph, which returns no Solution: the bisection from ``guess`` (a start,
    or the best epigraph control so far), INTERRUPTED at once, is the Solution kept and saved."""
    kept("bisection", bisection(mm, grid, plan.strategy(), nlp, guess=guess, **kw))
