"""solve() for discrete problems: Algorithm 2.1 over the SQP backends, a cpet.Solution out.

Problem (Q2) becomes the sequence Q2(ε) of canonical problems (P2), each an
NLP in the controls u(0..M−1) alone (the states follow from the recursion),
solved by SLSQP (default) or IPOPT with the gradients of Theorem 2.3.  After
every outer step the control is checked exactly at every k (``check``); the
rows of the outer loop are kept in ``Solution.outer``.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from ..errors import ProblemError, SolveError
from ..nlp import NLP, backend
from ..problem import _inside
from ..solution import Solution, Status
from ..strategies.base import judge
from .check import check
from .evaluate import DiscreteEvaluator
from .functionals import DiscreteFunctionals
from .problem import DiscreteProblem
from .transcription import Transcription

__all__ = ["solve"]

log = logging.getLogger(__name__)


def solve(problem: DiscreteProblem, strategy=None, nlp="slsqp", *, guess=None, tol: float = 1e-6,
          scale=None, callback=None, throw: bool = False) -> Solution:
    """Solve a discrete delayed optimal control problem, (Q2) by Algorithm 2.1 or (P2) directly.

    Parameters
    ----------
    problem : the DiscreteProblem.
    strategy : None or "transcription" or a Transcription (the default when the problem has
        all-time-step constraints), or "direct" (only for problems without them).
    nlp : "slsqp" (default), "ipopt", or a backend object.
    guess : initial control: None (middle of the bounds), a number, r numbers, an (M × r)
        array, or an earlier Solution.
    tol : feasibility tolerance of the exact check for success.
    scale : typical magnitude of each control (r numbers) for the NLP's variable scaling;
        default from the bounds.
    callback : called with each outer step's row (dict).
    throw : raise SolveError (carrying the Solution) unless the solve succeeds.
    """
    if not isinstance(problem, DiscreteProblem):
        raise ProblemError(f"problem: expected a cpet.discrete.DiscreteProblem, got {type(problem).__name__}.")
    if not (np.isfinite(tol) and tol > 0):
        raise ProblemError(f"tol: got {tol}; give a positive feasibility tolerance such as 1e-6.")
    strat = _strategy(strategy, problem)
    backend_ = backend(nlp)
    t0 = time.perf_counter()
    if strat is None:
        fs = DiscreteFunctionals(problem)
        fs.add_cost()
        fs.add_canonical()
        schedule: list = [None]
    else:
        fs, schedule = strat.functionals(problem), strat.schedule()
    ev = DiscreteEvaluator(fs)
    build = time.perf_counter() - t0
    lbz, ubz = (np.tile(b, problem.M) for b in problem.control_bounds)
    z = _initial(problem, guess)
    D = np.tile(_scale(problem, scale, z), problem.M)
    rows, nit = [], 0
    t1 = time.perf_counter()
    for step, eps in enumerate(schedule, start=1):
        w = np.zeros(0) if eps is None else np.array([eps])
        ts = time.perf_counter()
        res = backend_.solve(NLP(ev, w, z, lbz, ubz, fs.lbg, fs.ubg, scale=D))
        ver = check(problem, res.z, tol)
        nit += res.nit
        row = {"step": step, "eps": np.nan if eps is None else eps, "cost": ver["cost"], "violation": ver["max_violation"],
               "nit": res.nit, "nlp_status": res.status, "seconds": time.perf_counter() - ts, "message": res.message}
        rows.append(row)
        log.info("outer step %d: eps %s, cost %.9g, max violation %.3g, %s", step, eps, ver["cost"], ver["max_violation"], res.status)
        if callback is not None:
            callback(dict(row))
        z = res.z
        if res.status in ("interrupted", "numerical"):
            break
    status, message = judge(res, ver, tol) if strat is None else strat.status(res, ver, rows, tol)
    timing = {"build": build, "solve": time.perf_counter() - t1}
    sol = _solution(problem, fs, ev, strat, backend_, res.z, w, ver, rows, nit, status, message, timing)
    if throw and not sol.success:
        raise SolveError(f"{problem.name}: {sol.status.value} ({sol.message})", sol)
    return sol


def _strategy(value, problem: DiscreteProblem):
    """None for the direct NLP (no all-time-step constraints), else a Transcription."""
    if isinstance(value, str) and value.lower() == "direct":
        if problem.step_constraints:
            raise ProblemError("strategy: 'direct' ignores the all-time-step constraints "
                               f"{problem.step_names()}; use 'transcription' (Algorithm 2.1).")
        return None
    if value is None or (isinstance(value, str) and value.lower() == "transcription"):
        return Transcription() if problem.step_constraints else None
    if isinstance(value, Transcription):
        return value if problem.step_constraints else None
    raise ProblemError(f"strategy: {value!r} is not a discrete strategy; use 'transcription', 'direct' or a Transcription.")


def _initial(pb: DiscreteProblem, guess) -> np.ndarray:
    lo, hi = pb.control_bounds
    if guess is None:
        U = np.tile(_inside(lo, hi), (pb.M, 1))
    elif isinstance(guess, Solution):
        U = np.asarray(guess.sigma, dtype=float)
    else:
        try:
            arr = np.asarray(guess, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ProblemError(f"guess: not numeric ({exc}); give a number, {pb.r} numbers or an (M × r) array.") from exc
        U = np.broadcast_to(arr.reshape(-1), (pb.M, pb.r)) if arr.size in (1, pb.r) else arr
    if U.shape != (pb.M, pb.r) or not np.isfinite(U).all():
        raise ProblemError(f"guess: shape {np.shape(U)}; give a finite number, {pb.r} numbers or an array of shape ({pb.M}, {pb.r}).")
    return np.clip(U, lo, hi).reshape(-1).astype(float)


def _scale(pb: DiscreteProblem, scale, z) -> np.ndarray:
    if scale is not None:
        s = np.broadcast_to(np.asarray(scale, dtype=float).reshape(-1), (pb.r,)).copy()
        if not (np.isfinite(s).all() and (s > 0).all()):
            raise ProblemError(f"scale: got {s.tolist()}; give {pb.r} positive typical control magnitudes.")
        return s
    lo, hi = pb.control_bounds
    mag = np.fmax(np.where(np.isfinite(lo), np.abs(lo), 0.0), np.where(np.isfinite(hi), np.abs(hi), 0.0))
    guess = np.abs(z.reshape(pb.M, pb.r)).max(axis=0)
    return np.where(mag > 0, mag, np.maximum(guess, 1.0))


def _solution(pb, fs, ev, strat, backend_, z, w, ver, rows, nit, status, message, timing) -> Solution:
    """The frozen record: t = k, x (n × M+1), u held over the last step, costate of the cost."""
    t2 = time.perf_counter()
    U = np.asarray(z, dtype=float).reshape(pb.M, pb.r)
    F = ev.values(z, w)
    costate = ev.costate(z, w)[0]
    timing["verify"] = time.perf_counter() - t2
    k = np.arange(pb.M + 1, dtype=float)
    return Solution(
        status=status,
        message=message,
        cost=float(ver["cost"]) if np.isfinite(ver.get("cost", np.nan)) else float(F[0]),
        z=np.asarray(z, dtype=float),
        sigma=U,
        theta=np.ones(pb.M),
        switching_times=k,
        params=np.zeros(0),
        t=k,
        x=ver["x"],
        u=np.vstack([U, U[-1:]]).T,
        costate=costate,
        violation={name: {"max": c["max"], "t": c["t"]} for name, c in ver["constraints"].items()},
        outer=rows,
        nit=nit,
        nfev=ev.nfev + ev.njev,
        timing=timing,
        names={"states": list(pb.states), "controls": list(pb.controls), "params": [],
               "path": pb.step_names(), "functionals": fs.names},
        strategy="direct" if strat is None else strat.name,
        nlp=backend_.name,
        grid={"p": pb.M, "family": "constant", "time_scaling": False, "steps": 1, "scheme": "discrete"},
        verification={key: v for key, v in ver.items() if key not in ("x",)},
        extra={"strategy_settings": {} if strat is None else strat.settings(), "w": np.asarray(w, dtype=float),
               "functionals": F, "hx": pb.hx, "hu": pb.hu},
        problem_name=pb.name,
        problem=pb,
    )
