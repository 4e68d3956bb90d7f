"""The start pipeline of ``solve()``: several starts of the same problem, the best verified kept.

With time scaling the NLP has p more decisions (the durations θ_k) and more local
minima, and from a poor guess its duration derivatives may vanish (u ≡ 0 on a system at
rest: nothing moves whatever θ is).  The pipeline guards against both:

* ``cold``   the time-scaled problem from the guess;
* ``equal``  the same problem on equal intervals (time scaling off) from the guess;
* ``warm``   the time-scaled problem started at the ``equal`` solution, with the strategy's
  ``warm()`` settings — the equal-interval control is a feasible point of the time-scaled
  problem, so this start cannot end above it unless the NLP fails;
* ``guess-equal``, ``guess-warm`` when no guess was given and ``equal`` did not verify: the
  same two from the constant control that violates the constraints least (``guess.pick_constant``);
* ``random-i`` (``Starts.random``) the time-scaled problem from random decision vectors
  within the bounds (``batch.random_starts``), on a Dask client when one is given;
* ``from-guess`` (with ``Starts.warm``) when the guess is a point — a Solution or a decision
  vector — that verify() finds feasible at a lower cost than every start above: the strategy's
  ``warm()`` run from that point.  The ``cold`` start's continuation begins from loose parameters
  and can leave a good start for a worse point: bryson-denham at p = 20 from CasADi's time-scaled
  optimum (verified 4.0101006) ended at 4.0333 cold and 4.0132 warm; ``warm()`` from it reaches
  4.0100999;
* ``polish`` (``Starts.polish``) when the best of the starts above is FEASIBLE because its last
  NLP solve stopped without converging (``NLPStatus`` MAX_ITER, FAILED or ACCEPTABLE: the
  iteration limit, a stalled line search) on the verified point it returns: the strategy's ``warm()`` run
  again from that point on the same grid, with IPOPT and the exact Hessian of the Lagrangian
  (``cpet.hessian``, second-order adjoints of the step map) in place of SLSQP's quasi-Newton
  model.  A badly conditioned time-scaled NLP (the zoo's hypersensitive: intervals from 0.023 to
  3.5 long) stalls SLSQP at 2000 iterations, 0.03 % above the optimum; IPOPT with the exact
  Hessian converges from there in about 600 iterations.  A FEASIBLE start whose outer loop ended
  otherwise (its budget spent after converged solves, or after failed solves at violated points
  with an earlier converged iterate kept: Algorithm 5.1 as printed on the crane at p = 10, where
  IPOPT ran 3000 iterations on each outer step) is not polished, nor one that ran on IPOPT with the
  exact Hessian already and stopped other than at its iteration limit (``_polish_repeats``).  It
  never runs when the best start is SUCCESS, so it cannot change a converged answer; its result
  competes with the other starts under the rule below.

With ``Starts.parallel`` (the default) the cold start runs in a second thread while the equal and
warm starts run in the caller's (``_cold_beside``): the three are independent of each other but for
warm's use of equal, and CasADi evaluates the sweeps with the GIL released, so the two chains'
evaluations overlap (everything else takes turns, ``cpet.turns``); measured on the zoo
(``benchmarks/results/compare_zoo.json``): 0.96 of the sequential wall time, median (0.69–1.14), the
same numbers.
It applies on SLSQP, with at least two cores, in the outermost solve() of the main thread (where a
Ctrl-C reaches both threads); a callback is then called from both threads, one call at a time (the
threads take turns for everything but an evaluation).

The Solution returned is the start with the lowest verified cost (a FEASIBLE start, whose NLP
did not converge, only when it beats every SUCCESS by more than ``FEASIBLE_GAIN``); every start is recorded in ``Solution.starts`` and its outer steps carry its label.
Without time scaling ``cold`` is the only ordered start (``equal`` would repeat it).
"""

from __future__ import annotations

import math
import os
import threading
from dataclasses import dataclass, replace

import numpy as np

from . import interrupts
from .errors import OptionsError
from .nlp.base import NLPStatus
from .records import StartRecord
from .solution import Solution, Status
from .turns import taking_turns

__all__ = ["Starts", "starts_from", "solve_starts"]

VERIFIED = (Status.SUCCESS, Status.FEASIBLE)


@dataclass(frozen=True)
class Starts:
    """Which starts ``solve()`` runs.

    Parameters
    ----------
    cold, equal, warm : the three ordered starts (module docstring); ``equal`` and ``warm`` apply
        with time scaling only.  ``warm`` also allows the ``from-guess`` start.
    fallback : when no guess was given and the equal-interval start (the single start without
        time scaling) does not verify, solve it again, and warm from it, starting at the constant
        control that violates the constraints least (``guess.pick_constant``).
    random : number of additional random starts.
    seed : seed of the random starts (the same seed gives the same starts).
    polish : when the best start is FEASIBLE because its last NLP solve stopped unconverged, continue
        from it with IPOPT and the exact Hessian (module docstring).
    parallel : run the cold start in a second thread while the equal-interval start and the warm start
        from it run (module docstring): on SLSQP, with two cores, in the outermost solve() of the main
        thread; the same Solution as in sequence.
    """

    cold: bool = True
    equal: bool = True
    warm: bool = True
    fallback: bool = True
    random: int = 0
    seed: int = 0
    polish: bool = True
    parallel: bool = True

    def __post_init__(self):
        for name in ("cold", "equal", "warm", "fallback", "polish", "parallel"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise OptionsError(f"Starts.{name}: got {getattr(self, name)!r}; give True or False.")
        if isinstance(self.random, bool) or not isinstance(self.random, (int, np.integer)) or self.random < 0:
            raise OptionsError(f"Starts.random: got {self.random!r}; give the number of random starts, an integer ≥ 0.")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)):
            raise OptionsError(f"Starts.seed: got {self.seed!r}; give an integer seed.")
        if not (self.cold or self.equal or self.random):
            raise OptionsError("starts: no start is left (cold, equal and random are all off); keep at least one.")


def starts_from(value) -> Starts:
    """``starts=`` of solve(): None or "pipeline" (the default), "single" (one cold start, no polish), an integer N
    (the pipeline plus N random starts), or a Starts."""
    if value is None or value == "pipeline":
        return Starts()
    if value == "single":
        return Starts(equal=False, warm=False, fallback=False, polish=False)
    if isinstance(value, Starts):
        return value
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return Starts(random=int(value))
    raise OptionsError(f"starts: got {value!r}; give None (the start pipeline), 'single', a number of extra random "
                       "starts, or a cpet.starts.Starts.")


def solve_starts(problem, grid, strat, backend_, starts: Starts, guess, kw: dict, client=None) -> Solution:
    """Run the starts; return the best verified Solution with every start recorded."""
    from .solve import solve_once

    def run(label, g, strategy=strat, on=grid, nlp=backend_):
        sol = solve_once(problem, on, strategy, nlp, guess=g, label=label, **kw)
        return label, sol

    done: list[tuple[str, Solution]] = []
    try:
        with interrupts.surfaced():
            return _pipeline(problem, grid, strat, backend_, starts, guess, kw, client, run, done)
    except KeyboardInterrupt:                  # between two starts: what the finished ones found is kept
        if not done:
            raise
        label, sol = done[-1]
        done[-1] = (label, replace(sol, status=Status.INTERRUPTED, message="interrupted by the user after this start"))
        return _best(done)


def _pipeline(problem, grid, strat, backend_, starts: Starts, guess, kw: dict, client, run, done: list) -> Solution:
    """The starts of ``starts`` in order (cold, equal, warm; the fallback; random; polish), appended to ``done``.

    Without an equal-interval form of the problem (waypoints with a free horizon: fixed switching
    times cannot meet a fixed waypoint time while T moves) the time-scaled start runs alone."""
    ordered = grid.time_scaling and not (problem.waypoints and problem.free_T)
    if not (starts.cold or starts.random or (ordered and starts.equal)):
        raise OptionsError("starts: no start applies to this grid (cold=False, no random starts, and the equal-interval "
                           "start needs time scaling); keep cold=True or give Starts(random=N).")
    plan = [("cold" if ordered else "", lambda: run("cold" if ordered else "", guess))] if starts.cold else []
    if ordered and starts.equal:
        plan.append(("equal", lambda: run("equal", _equal_guess(problem, grid, strat, guess),
                                          on=replace(grid, time_scaling=False))))
        if starts.warm:
            plan.append(("warm", lambda: _warm(run, done, strat)))
    if starts.parallel and len(plan) > 1 and plan[0][0] == "cold" and _may_run_concurrently(backend_):
        _cold_beside(plan, done)
        if _interrupted(done):
            return _best(done)
    else:
        for _, start in plan:
            result = start()
            if result is not None:
                done.append(result)
            if _interrupted(done):                 # Ctrl-C ends the whole run, not only this start
                return _best(done)
    if guess is None and starts.fallback and not _interrupted(done) and _needs_fallback(done, ordered):
        done += _fallback(run, problem, grid, strat, ordered, starts)
        if _interrupted(done):
            return _best(done)
    if starts.random:
        done += _random(problem, grid, strat, backend_, starts, kw, client)
    if starts.warm and not _interrupted(done):
        done += _from_guess(run, done, problem, grid, strat, guess, kw)
    if starts.polish and not _interrupted(done):
        done += _polish(run, done, grid, strat, backend_)
    return _best(done)


def _may_run_concurrently(backend_) -> bool:
    """Whether the cold start may run in a second thread: two cores, SLSQP (whose solves share no state:
    IPOPT's solvers are cached per structure and would be shared), and a Ctrl-C that reaches both threads
    (``interrupts.guarded``: the outermost solve() in the main thread)."""
    from .nlp import SLSQP
    from .shooting import MultipleShooting

    inner = backend_.inner if isinstance(backend_, MultipleShooting) and backend_.when != "always" else backend_
    return isinstance(inner, SLSQP) and _cores() >= 2 and interrupts.guarded()


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:                     # not on Linux
        return os.cpu_count() or 1


def _cold_beside(plan: list, done: list) -> None:
    """The cold start in a second thread while the others of ``plan`` (equal, then warm from it) run in
    this one; ``done`` gets them in the order of ``plan``, as a sequential run gives them.

    The two threads take turns (``cpet.turns``: CasADi's symbolic construction is not thread-safe)
    except while a compiled sweep evaluates, which CasADi does with the GIL released: on two cores the
    two threads' sweeps run at once.  The numbers are those of the same starts run in sequence (every
    structure and buffer they share is read-only or per thread; SLSQP holds BLAS to one thread while
    either solves).  A Ctrl-C reaches the cold start through ``interrupts.check()`` and ends both; an
    error in it is raised here."""
    outcome: dict = {}

    def cold():
        try:
            with taking_turns():
                outcome["result"] = plan[0][1]()
        except BaseException as exc:           # raised below, in the caller's thread
            outcome["error"] = exc
        result = outcome.get("result")
        if isinstance(outcome.get("error"), KeyboardInterrupt) or (result is not None and _interrupted([result])):
            interrupts.fire()                  # interrupted here (a callback's KeyboardInterrupt): end the other's too

    worker = threading.Thread(target=cold, name="cpet-cold-start", daemon=True)
    worker.start()
    try:
        with taking_turns():
            for _, start in plan[1:]:
                result = start()
                if result is not None:
                    done.append(result)
                if _interrupted(done):
                    interrupts.fire()          # the cold start ends too, at its next evaluation
                    break
    except KeyboardInterrupt:
        interrupts.fire()
        raise
    finally:
        _join(worker)
        if outcome.get("result") is not None:   # kept also when a Ctrl-C ends this thread's starts
            done.insert(0, outcome["result"])
    if "error" in outcome:
        raise outcome["error"]


def _join(worker: threading.Thread) -> None:
    """Wait for ``worker``; a Ctrl-C while waiting has reached it too (``interrupts.check``), so wait on."""
    while worker.is_alive():
        try:
            worker.join()
        except KeyboardInterrupt:
            continue


def _equal_guess(problem, grid, strat, guess):
    """The equal-interval start's guess: a decision vector of the time-scaled layout is read as its
    control u(t), horizon and parameters on the equal-interval layout (the vector's θ entries have
    no place there); any other guess as given."""
    ts = grid.layout(problem, strat.n_extra)
    if not (isinstance(guess, np.ndarray) and guess.ndim == 1 and guess.size == ts.n_core):
        return guess
    z = ts.with_core(guess)
    equal = replace(grid, time_scaling=False).layout(problem, strat.n_extra)
    u = lambda t: ts.control_at(z, np.array([t]))[0]  # noqa: E731
    start = equal.initial_guess(u, T=float(ts.switching_times(z)[-1]), params=z[ts.slices["params"]])
    return start[:equal.n_core]


def _needs_fallback(done, ordered: bool) -> bool:
    """The start the pipeline builds on did not verify: equal intervals (time scaling) or the single start."""
    key = "equal" if ordered else ""
    base = dict(done).get(key)
    return base is not None and base.status not in VERIFIED


def _fallback(run, problem, grid, strat, ordered: bool, starts) -> list:
    """The same starts again from the constant control that violates the constraints least
    (``guess.pick_constant``); labelled ``guess-equal`` and ``guess-warm`` (``guess`` without time scaling)."""
    from .guess import pick_constant

    control = _ramped(problem, pick_constant(problem)[0])
    if not ordered:
        return [run("guess", control)]
    out = [run("guess-equal", control, on=replace(grid, time_scaling=False))]
    fixed = out[0][1]
    if starts.warm and fixed.status not in (Status.NUMERICAL, Status.INTERRUPTED):
        out.append(run("guess-warm", fixed, strategy=strat.warm()))
    return out


RAMP = 0.1


def _ramped(problem, c: np.ndarray):
    """u(t) = c + RAMP·(2t/T − 1)·max(1, |c|), clipped to the bounds: a constant control makes the
    Jacobian rows of constraints with time-invariant integrands parallel (a chain's length and end
    height at a constant slope: SLSQP's singular LSQ subproblem); the small ramp separates them."""
    lo, hi = problem.control_bounds
    T = problem.T_guess
    return lambda t: np.clip(c + RAMP * (2.0 * t / T - 1.0) * np.maximum(1.0, np.abs(c)), lo, hi)


def _warm(run, done, strat):
    """The warm start from the equal-interval solution, unless that one could not be used."""
    fixed = dict(done).get("equal")
    if fixed is None or fixed.status in (Status.NUMERICAL, Status.INTERRUPTED):
        return None
    return run("warm", fixed, strategy=strat.warm())


def _from_guess(run, done, problem, grid, strat, guess, kw: dict) -> list:
    """The ``from-guess`` start (module docstring) when the given start is a point (a Solution or a
    decision vector) that verify() finds feasible at a lower cost than every verified start: the
    strategy's ``warm()`` run from it, else nothing."""
    layout = grid.layout(problem, strat.n_extra)
    point = isinstance(guess, Solution) or (isinstance(guess, np.ndarray) and guess.ndim == 1
                                             and guess.size == layout.n_core)
    if not point or not done:
        return []
    cost = _verified_cost(problem, layout, strat, guess, kw)
    best = _chosen(done)
    if cost is None or (best.status in VERIFIED and best.cost <= cost + FEASIBLE_GAIN * max(1.0, abs(cost))):
        return []
    return [run("from-guess", guess, strategy=strat.warm())]


def _verified_cost(problem, layout, strat, guess, kw: dict):
    """verify()'s cost of ``guess`` on ``layout`` when it is feasible at solve()'s tolerance, else None."""
    from .guess import initial_z
    from .verify import verify

    ver = verify(problem, layout, initial_z(layout, guess, extra=strat.extra_bounds()[2]),
                 points_per_unit=kw["verify_points"], tol=kw["tol"])
    return float(ver.cost) if ver.feasible(kw["tol"]) and math.isfinite(ver.cost) else None


#: IPOPT's iteration limit in the polish start (the zoo's hypersensitive needs about 600 from SLSQP's limit).
POLISH_MAXITER = 3000


def _polish_backend(backend_):
    """The NLP of the polish start: IPOPT with the exact Hessian of the Lagrangian — the given IPOPT's
    other options when the starts ran on IPOPT — and at least ``POLISH_MAXITER`` iterations."""
    from .nlp import IPOPT
    from .shooting import MultipleShooting

    if isinstance(backend_, MultipleShooting):
        return replace(backend_, inner=_polish_backend(backend_.inner))
    if isinstance(backend_, IPOPT):
        return replace(backend_, hessian="exact", maxiter=max(backend_.maxiter, POLISH_MAXITER))
    return IPOPT(maxiter=POLISH_MAXITER)


def _polish(run, done, grid, strat, backend_) -> list:
    """The polish start (module docstring) when the chosen start is FEASIBLE and its last NLP solve
    stalled, else nothing: the strategy's warm() run from that Solution on its own grid with
    ``_polish_backend``."""
    best = _chosen(done)
    if best.status is not Status.FEASIBLE or not _stalled(best) or _polish_repeats(backend_, best):
        return []
    origin = next(label or "single" for label, sol in done if sol is best)
    label, sol = run("polish", best, strategy=strat.warm(), on=best.grid if best.grid is not None else grid,
                     nlp=_polish_backend(backend_))
    return [(label, replace(sol, message=f"{sol.message}; continued from start {origin}"))]


#: How an NLP solve that the polish start continues ended: verified, not converged, not a failure.
STALLED = (NLPStatus.MAX_ITER, NLPStatus.FAILED, NLPStatus.ACCEPTABLE)


def _stalled(sol: Solution) -> bool:
    """The start's last NLP solve stopped without converging (``STALLED``) at a point verify() found
    feasible — the point the start returns; a last solve at a violated point means the start returns
    an earlier iterate, and its outer loop, not that NLP, ended the start."""
    if not sol.outer:
        return False
    last = sol.outer[-1]
    return last.nlp_status in STALLED and last.violation <= _tol(sol)


def _polish_repeats(backend_, sol: Solution) -> bool:
    """The start already ran on what the polish would bring: IPOPT with the exact Hessian, and its last
    NLP solve stopped other than at IPOPT's own iteration limit (at its acceptable level, failed, or at
    a resume's smaller cap, ``strategies.base.resume_maxiter``), which the polish's larger limit would
    not change.  Measured on bryson-denham with nlp="ipopt": such a polish ran 34 s and moved the
    cost by 3e-14."""
    from .nlp import IPOPT
    from .shooting import MultipleShooting

    lifted = isinstance(backend_, MultipleShooting)
    inner = backend_.inner if lifted else backend_
    if not isinstance(inner, IPOPT):
        return False
    exact = inner.hessian_for(sol.z.size, dense=not (lifted and backend_.when == "always")) == "exact"
    last = sol.outer[-1]
    return exact and not (last.nlp_status is NLPStatus.MAX_ITER and last.nit >= inner.maxiter)


def _interrupted(done) -> bool:
    return any(sol.status is Status.INTERRUPTED for _, sol in done)


def _random(problem, grid, strat, backend_, starts: Starts, kw: dict, client) -> list:
    """The random starts (in this process, or one Dask task each)."""
    from .batch.multistart import random_starts
    from .solve import solve_once

    Z = random_starts(problem, grid, starts.random, starts.seed)
    labels = [f"random-{i + 1}" for i in range(starts.random)]
    if client is None:
        return [(lab, solve_once(problem, grid, strat, backend_, guess=z, label=lab, **kw)) for lab, z in zip(labels, Z)]
    from .batch.cluster import run_tasks

    task = _RandomStart(problem, grid, strat, backend_, {k: v for k, v in kw.items() if k != "callback"})
    found: dict = {}
    run_tasks(client, task, {lab: (lab, z) for lab, z in zip(labels, Z)}, retries=1,
              on_done=lambda name, result, error: found.__setitem__(name, result if error is None else error))
    out = []
    for lab in labels:
        res = found[lab]
        if isinstance(res, Exception):
            continue                               # a start lost with its worker: the others decide
        out.append((lab, replace(Solution.from_dict(res, source=lab), problem=problem)))
    return out


@dataclass(frozen=True)
class _RandomStart:
    """One random start as a Dask task (returns the Solution's dict)."""

    problem: object
    grid: object
    strategy: object
    backend: object
    kw: dict

    def __call__(self, label, z):
        from .solve import solve_once

        sol = solve_once(self.problem, self.grid, self.strategy, self.backend, guess=np.asarray(z), label=label, **self.kw)
        return sol.to_dict()


FEASIBLE_GAIN = 1e-6   # a FEASIBLE start must beat the best SUCCESS by this much (relative) to be chosen


def _lowest(done: list, status: Status):
    found = [sol for _, sol in done if sol.status is status and math.isfinite(sol.cost)]
    return min(found, key=lambda sol: sol.cost) if found else None


def _chosen(done: list) -> Solution:
    """The start ``_best`` returns (without the record of the others)."""
    solved, feasible = _lowest(done, Status.SUCCESS), _lowest(done, Status.FEASIBLE)
    if solved is not None and (feasible is None or feasible.cost >= solved.cost - FEASIBLE_GAIN * max(1.0, abs(solved.cost))):
        return solved
    if feasible is not None:
        return feasible
    return done[0][1]


def _best(done: list) -> Solution:
    """The lowest verified cost: a SUCCESS, unless a FEASIBLE start (verified, its NLP not converged) is
    lower by more than FEASIBLE_GAIN relative — then that one, with its status; the first start when
    none verified.

    An interrupted start ends the pipeline (``_interrupted_best``).
    """
    if _interrupted(done):
        return _interrupted_best(done)
    best = _chosen(done)
    records = tuple(StartRecord(label or "single", sol.status.name, sol.cost, sol.max_violation,
                                sol.timing.build + sol.timing.solve, chosen=sol is best) for label, sol in done)
    if len(done) == 1:
        return best
    return replace(best, starts=records, message=f"{best.message} [start {_label_of(done, best)}, best of {len(done)}]")


def _interrupted_best(done: list) -> Solution:
    """After a Ctrl-C: the lowest-cost start whose kept iterate verified within its tolerance, else the
    interrupted start itself — always with status INTERRUPTED, so that Ctrl-C is never answered with
    "solved"."""
    label, stopped = next((lab, sol) for lab, sol in done if sol.status is Status.INTERRUPTED)
    ok = [sol for _, sol in done if sol.verification.ok and math.isfinite(sol.cost)
          and sol.verification.feasible(_tol(sol))]
    best = min(ok, key=lambda sol: sol.cost) if ok else stopped
    message = stopped.message
    if best is not stopped:
        message = f"interrupted by the user in start {label or 'single'}; the best verified start is kept"
    records = tuple(StartRecord(lab or "single", sol.status.name, sol.cost, sol.max_violation,
                                sol.timing.build + sol.timing.solve, chosen=sol is best) for lab, sol in done)
    best = replace(best, status=Status.INTERRUPTED, message=message)
    if len(done) == 1:
        return best
    return replace(best, starts=records, message=f"{message} [start {_label_of(done, best, records)}, of {len(done)}]")


def _tol(sol: Solution) -> float:
    return sol.verification.settings.tol


def _label_of(done, best, records=None) -> str:
    if records is not None:
        return next(r.label for r in records if r.chosen)
    return next(label or "single" for label, sol in done if sol is best)
