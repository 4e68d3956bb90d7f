"""SLSQP from scipy: the sequential quadratic programming method of the thesis (like NLPQL)."""

from __future__ import annotations

import contextlib
import ctypes
import functools
import itertools
import threading
import warnings
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize

from .. import interrupts
from ..errors import OptionsError
from .base import NLP, BestIterate, NLPBackend, NLPResult, NLPStatus, NumericalFailure, fixed_result, locate_nonfinite

__all__ = ["SLSQP"]

_BLAS_LOCK = threading.Lock()
_BLAS = {"users": 0, "restore": [], "per_thread": ()}   # active users; (setter, count) to put back; see below


@contextlib.contextmanager
def single_blas_thread():
    """BLAS limited to one thread while any SLSQP solve or verify() runs, restored when the last one ends.

    SLSQP's steps call BLAS and LAPACK, and a step computed while OpenBLAS ran two threads can
    differ in its last bits from one computed with one thread; SLSQP then stops at another
    iterate (measured: 1 to 9 of 20 concurrent solves took a step 2e-16 to 3e-13 away from the
    sequential one and ended up to 2.4e-7 away in z; none with ``OPENBLAS_NUM_THREADS=1``).
    Every solve therefore runs with one BLAS thread, concurrent or not.  A pthreads OpenBLAS
    (numpy's and scipy's wheels) has one count for the whole process: it is set to one when the
    first concurrent user enters and restored when the last leaves, reference counted under a
    lock, through the library's own ``openblas_set_num_threads``.  Not through threadpoolctl:
    it applies a pthreads OpenBLAS limit only from the thread that first set one and silently
    ignores the others; nor ``openblas_set_num_threads_local``: in a pthreads build it sets the
    same process-wide count (saved and restored by each thread around its own solve, it put two
    threads back while other solves ran).
    A library whose count is per thread (OpenBLAS on OpenMP) is limited in the calling thread.
    scipy's SLSQP itself keeps its state in the arguments of each call and needs no lock.
    """
    with _BLAS_LOCK:
        if _BLAS["users"] == 0:
            _BLAS["restore"], _BLAS["per_thread"] = _limit_process_wide()
        _BLAS["users"] += 1
        per_thread = _BLAS["per_thread"]
    previous = [(lib, lib.get_num_threads()) for lib in per_thread]
    try:
        for lib, _ in previous:
            lib.set_num_threads(1)
        yield
    finally:
        for lib, n in previous:
            lib.set_num_threads(n)
        with _BLAS_LOCK:
            _BLAS["users"] -= 1
            if _BLAS["users"] == 0:
                for set_count, n in _BLAS["restore"]:
                    set_count(n)
                _BLAS["restore"], _BLAS["per_thread"] = [], ()


@functools.lru_cache(maxsize=1)
def _blas_libraries() -> tuple:
    """threadpoolctl's controllers of the loaded BLAS libraries, found once per process (a scan of the
    loaded libraries takes ~4 ms, and each solve and verify() entered it; the BLAS that SLSQP and
    verify() call, numpy's and scipy's, are loaded when this module imports scipy.optimize)."""
    from threadpoolctl import ThreadpoolController

    return tuple(ThreadpoolController().select(user_api="blas").lib_controllers)


def _limit_process_wide() -> tuple[list, tuple]:
    """Every loaded BLAS with a process-wide count set to one: returns ((setter, original count), ...)
    to restore, and the libraries whose count is per thread (left to the calling threads)."""
    restore, per_thread = [], []
    for lib in _blas_libraries():
        if lib.internal_api == "openblas" and getattr(lib, "threading_layer", None) == "openmp":
            per_thread.append(lib)          # threadpoolctl sets it with omp_set_num_threads: per thread
            continue
        n = lib.get_num_threads()
        set_count = _openblas_setter(lib) if lib.internal_api == "openblas" else lib.set_num_threads
        if n is None or set_count is None:
            continue
        set_count(1)
        restore.append((set_count, max(int(n), 1)))
    return restore, tuple(per_thread)


def _openblas_setter(lib):
    """OpenBLAS's own ``openblas_set_num_threads`` (with the prefix and suffix of its build)."""
    for prefix, suffix in itertools.product(("", "scipy_"), ("", "64_", "_64")):
        fn = getattr(lib.dynlib, f"{prefix}openblas_set_num_threads{suffix}", None)
        if fn is not None:
            fn.restype, fn.argtypes = None, [ctypes.c_int]
            return fn
    return None


MAX_WORKSPACE_BYTES = 2 * 2**30


def workspace_bytes(n: int, m: int, meq: int = 0) -> int:
    """Bytes SLSQP allocates for n variables, m constraints (meq equalities) and the dense Jacobian.

    scipy's buffer (``scipy.optimize._slsqp_py``: n(n+1)/2 + 3mn − (m + 5n + 7)meq + 9m + 8n² + 35n
    + meq² + 28 doubles, plus 2n(n+1) without inequalities; the bounds count as inequalities)
    and the (m + 1) × n Jacobian of the functionals.
    """
    words = n * (n + 1) // 2 + 3 * m * n - (m + 5 * n + 7) * meq + 9 * m + 8 * n * n + 35 * n + meq * meq + 28
    return 8 * (words + (m + 1) * n)


def _positive(owner, name, value, integer=False):
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool) if integer else \
        isinstance(value, (int, float, np.number)) and not isinstance(value, bool) and np.isfinite(value)
    if not ok or value < (0 if name in ("restarts",) else 1e-300):
        raise OptionsError(f"{owner}.{name}: got {value!r}; give a {'whole number' if integer else 'finite number'} "
                           f"{'≥ 0' if name == 'restarts' else '> 0'}.")
    return int(value) if integer else float(value)


#: ``objective_scale="auto"``: an objective below this share of its start's largest scaled gradient entry
#: counts as zero there, and the gradient sets its magnitude (SLSQP's class docstring).  A share of 1e-2
#: would also catch outer steps of the exact penalty, whose ε-gradient is large (|F0|/g from 2e-4 to 9e-3
#: on bryson-denham and rayleigh-mixed), and move their results: only a start where the objective is
#: (nearly) zero is meant.
VANISHING = 1e-6


@dataclass(frozen=True, repr=False)
class SLSQP(NLPBackend):
    """scipy's SLSQP with exact gradients from the Evaluator.

    Parameters
    ----------
    ftol : SLSQP's stopping tolerance on the (scaled) objective.
    maxiter : iteration limit (2000: a time-scaled problem on 50 intervals, 100 decisions, needs 500–800
        SLSQP iterations on the zoo's van-der-pol and hypersensitive-linear).
    objective_scale : "auto" divides the objective by its magnitude at the start, |F0(z0)|, the factor
        clipped to [1e-6, 1e6] (SLSQP's tolerance is absolute), or a number.  Where the objective
        vanishes at the start, |F0(z0)| < VANISHING·g with g = ‖D ∇F0(z0)‖∞ the change a step
        of the typical magnitudes D makes, g is the magnitude instead (a fuel cost from zero thrust:
        |F0(z0)| = 0 would give the factor 1e6, at which SLSQP's line search fails at once on the zoo's
        moon lander, or stops "successfully" at a point far from optimal).
    restarts, radius : when a trial point of SLSQP's line search makes the functionals NaN or
        inf (a trajectory that blows up), SLSQP cannot back off by itself.  The solve restarts
        from the best iterate inside the box |z − z_best| ≤ radius·(typical z), up to
        ``restarts`` times: the radius shrinks tenfold after a further failure, and while a
        solution ends on the box's edge the box is re-centred there with twice the radius
        (a step bound, as in a trust-region SQP).  The restarts share the solve's ``maxiter``:
        once it is spent the solve ends MAX_ITER, on the step bound or not, and the outer loop
        and the start pipeline's polish take it from there (with a budget per re-centred run, one
        solve of the zoo's hypersensitive at p = 50, time-scaled, ran 8189 iterations).  0 restarts reports the failure at once.
    """

    name = "slsqp"
    ftol: float = 1e-10
    maxiter: int = 2000
    objective_scale: object = "auto"
    restarts: int = 8
    radius: float = 0.1

    def __post_init__(self):
        object.__setattr__(self, "ftol", _positive("SLSQP", "ftol", self.ftol))
        object.__setattr__(self, "maxiter", _positive("SLSQP", "maxiter", self.maxiter, integer=True))
        object.__setattr__(self, "restarts", _positive("SLSQP", "restarts", self.restarts, integer=True))
        object.__setattr__(self, "radius", _positive("SLSQP", "radius", self.radius))
        if self.objective_scale != "auto":
            object.__setattr__(self, "objective_scale", _positive("SLSQP", "objective_scale", self.objective_scale))

    def check_size(self, n: int, m: int) -> None:
        """OptionsError when SLSQP's dense workspace for n variables and m constraints exceeds 2 GiB
        (p = 10⁴ intervals would ask for 31 GiB)."""
        need = workspace_bytes(n, m)
        if need > MAX_WORKSPACE_BYTES:
            raise OptionsError(
                f"nlp='slsqp': an NLP of {n} variables and {m} constraints needs {need / 2**30:.1f} GiB of dense SLSQP "
                f"workspace, more than the {MAX_WORKSPACE_BYTES / 2**30:g} GiB cpet allows; use fewer control intervals "
                "(ControlGrid.p) or nlp='ipopt'.")

    def solve(self, nlp: NLP, callback=None) -> NLPResult:
        """SLSQP, restarted with a step bound after a NaN/inf trial point (see the class docstring)."""
        fixed = fixed_result(nlp)
        if fixed is not None:
            return fixed
        self.check_size(nlp.z0.size, nlp.lbg.size)
        res, at_start = self._solve_once(nlp, callback)
        if res.status is not NLPStatus.NUMERICAL or at_start or self.restarts == 0:
            return res
        failure, radius, nit, D = res.message, self.radius, res.nit, nlp.typical()
        budget = nlp.iterations(self.maxiter)
        for _ in range(self.restarts):
            if nit >= budget:              # the restarts share the solve's iteration limit
                res = replace(res, status=NLPStatus.MAX_ITER, message="Iteration limit reached")
                break
            lo, hi = np.maximum(nlp.lbz, res.z - radius * D), np.minimum(nlp.ubz, res.z + radius * D)
            res, _ = self._solve_once(replace(nlp, z0=res.z, lbz=lo, ubz=hi, maxiter=budget - nit), callback)
            nit += res.nit
            if res.status is NLPStatus.NUMERICAL:
                radius *= 0.1
                continue
            if res.status in (NLPStatus.INTERRUPTED, NLPStatus.MAX_ITER) or not _on_step_bound(res.z, lo, hi, nlp, D):
                break
            res, radius = replace(res, status=NLPStatus.FAILED), 2 * radius  # stopped by the step bound: re-centre
        return replace(res, nit=nit, message=f"{res.message} (restarted with a step bound after: {failure})")

    def _solve_once(self, nlp: NLP, callback=None) -> tuple[NLPResult, bool]:
        """One SLSQP run; returns (result, whether it failed already at the initial guess)."""
        ev = nlp.evaluator
        cache: dict = {}
        best = BestIterate(nlp)
        counts = {"nit": 0}

        def fj(z):
            interrupts.check()     # a Ctrl-C that CasADi's argument conversion swallowed
            key = z.tobytes()
            if key not in cache:
                cache.clear()
                F, J = nlp.values_and_jacobian(z)
                if not (np.all(np.isfinite(F)) and np.all(np.isfinite(J))):
                    raise NumericalFailure(z)
                cache[key] = (F, J)
                best.offer(z, F)
            return cache[key]

        D = nlp.typical()
        z0 = np.clip(np.asarray(nlp.z0, dtype=float), nlp.lbz, nlp.ubz)
        try:
            F0, J0 = fj(z0)
        except NumericalFailure as exc:  # already NaN at the initial guess: nothing to iterate from
            where = locate_nonfinite(nlp, exc.z)
            return best.result(NLPStatus.NUMERICAL, f"NaN or inf in the functionals at the initial guess: {where}",
                               counts["nit"], ev), True
        scale = self._scale(F0[0], J0[0] * D)
        cons, bounds = _constraints(nlp, D, lambda c: fj(c * D))

        def on_iter(ck, *_):
            counts["nit"] += 1
            if callback is not None:
                callback(ck * D)

        G = lambda c: fj(c * D)  # noqa: E731 - SLSQP works in scaled variables ζ = z / D
        try:
            # SLSQP's QPs are small and dense: BLAS threads only add overhead (8x CPU measured
            # on a loaded 2-core machine) and make results depend on the thread count.
            with warnings.catch_warnings(), single_blas_thread():
                warnings.simplefilter("ignore", RuntimeWarning)
                res = minimize(lambda c: G(c)[0][0] * scale, z0 / D, jac=lambda c: G(c)[1][0] * scale * D,
                               method="SLSQP", bounds=bounds, constraints=cons, callback=on_iter,
                               options={"ftol": self.ftol, "maxiter": nlp.iterations(self.maxiter)})
        except KeyboardInterrupt:
            return best.result(NLPStatus.INTERRUPTED, "interrupted by the user (KeyboardInterrupt)", counts["nit"], ev), False
        except NumericalFailure as exc:
            where = locate_nonfinite(nlp, exc.z)
            return best.result(NLPStatus.NUMERICAL, f"NaN or inf in the functionals at an iterate: {where}",
                               counts["nit"], ev), False
        z = np.clip(res.x * D, nlp.lbz, nlp.ubz)
        F = nlp.values(z)
        status = NLPStatus.CONVERGED if res.success else (NLPStatus.MAX_ITER if res.status == 9 else NLPStatus.FAILED)
        return NLPResult(z, float(F[0]), status, str(res.message), int(res.nit), ev.nfev, ev.njev), False

    def _scale(self, f0: float, scaled_gradient: np.ndarray) -> float:
        """The objective's factor: ``objective_scale``, or with "auto" the class docstring's rule."""
        if self.objective_scale != "auto":
            return float(self.objective_scale)
        g = float(np.max(np.abs(scaled_gradient), initial=0.0))
        magnitude = g if abs(f0) < VANISHING * g else abs(f0)
        return float(np.clip(1.0 / max(magnitude, 1e-12), 1e-6, 1e6))


def _constraints(nlp: NLP, D: np.ndarray, G) -> tuple[list, list]:
    """SLSQP's constraint dicts (equalities, lower and upper inequalities) and its scaled bounds."""
    eq = np.nonzero(nlp.lbg == nlp.ubg)[0]
    lo = np.nonzero((nlp.lbg != nlp.ubg) & np.isfinite(nlp.lbg))[0]
    hi = np.nonzero((nlp.lbg != nlp.ubg) & np.isfinite(nlp.ubg))[0]
    cons = []
    if eq.size:
        cons.append({"type": "eq", "fun": lambda c: G(c)[0][1:][eq] - nlp.lbg[eq], "jac": lambda c: G(c)[1][1:][eq] * D})
    if lo.size:
        cons.append({"type": "ineq", "fun": lambda c: G(c)[0][1:][lo] - nlp.lbg[lo], "jac": lambda c: G(c)[1][1:][lo] * D})
    if hi.size:
        cons.append({"type": "ineq", "fun": lambda c: nlp.ubg[hi] - G(c)[0][1:][hi], "jac": lambda c: -G(c)[1][1:][hi] * D})
    lbs, ubs = nlp.lbz / D, nlp.ubz / D
    bounds = list(zip(np.where(np.isfinite(lbs), lbs, None), np.where(np.isfinite(ubs), ubs, None)))
    return cons, bounds


def _on_step_bound(z, lo, hi, nlp: NLP, D) -> bool:
    """Whether z rests on a face of the step-bound box that is not one of the NLP's own bounds."""
    tight = 1e-8 * D
    return bool(np.any((z - lo <= tight) & (lo > nlp.lbz)) or np.any((hi - z <= tight) & (hi < nlp.ubz)))
