"""SLSQP from scipy: the sequential quadratic programming method of the thesis (like NLPQL)."""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

from .base import NLP, BestIterate, NLPResult, NumericalFailure, locate_nonfinite

__all__ = ["SLSQP"]


class SLSQP:
    """scipy's SLSQP with exact gradients from the Evaluator.

    Parameters
    ----------
    ftol : SLSQP's stopping tolerance on the (scaled) objective.
    maxiter : iteration limit.
    objective_scale : "auto" divides the objective by max(|F0(z0)|, 1e-12) clipped to [1e-6, 1e6]
        (SLSQP's tolerance is absolute), or a number.
    restarts, radius : when a trial point of SLSQP's line search makes the functionals NaN or
        inf (a trajectory that blows up), SLSQP cannot back off by itself.  The solve restarts
        from the best iterate inside the box |z − z_best| ≤ radius·(typical z), up to
        ``restarts`` times: the radius shrinks tenfold after a further failure, and while a
        solution ends on the box's edge the box is re-centred there with twice the radius
        (a step bound, as in a trust-region SQP).  0 restarts reports the failure at once.
    """

    name = "slsqp"

    def __init__(self, ftol: float = 1e-10, maxiter: int = 500, objective_scale="auto", restarts: int = 8,
                 radius: float = 0.1):
        self.ftol, self.maxiter, self.objective_scale = float(ftol), int(maxiter), objective_scale
        self.restarts, self.radius = int(restarts), float(radius)

    def solve(self, nlp: NLP, callback=None) -> NLPResult:
        """SLSQP, restarted with a step bound after a NaN/inf trial point (see the class docstring)."""
        res, at_start = self._solve_once(nlp, callback)
        if res.status != "numerical" or at_start or self.restarts == 0:
            return res
        failure, radius, nit, D = res.message, self.radius, res.nit, nlp.typical()
        for _ in range(self.restarts):
            lo, hi = np.maximum(nlp.lbz, res.z - radius * D), np.minimum(nlp.ubz, res.z + radius * D)
            res, _ = self._solve_once(replace(nlp, z0=res.z, lbz=lo, ubz=hi), callback)
            nit += res.nit
            if res.status == "numerical":
                radius *= 0.1
                continue
            if not _on_step_bound(res.z, lo, hi, nlp, D):
                break
            res.success, res.status, radius = False, "failed", 2 * radius  # stopped by the step bound: re-centre
        res.nit = nit
        res.message = f"{res.message} (restarted with a step bound after: {failure})"
        return res

    def _solve_once(self, nlp: NLP, callback=None) -> tuple[NLPResult, bool]:
        """One SLSQP run; returns (result, whether it failed already at the initial guess)."""
        ev, w = nlp.evaluator, nlp.w
        cache: dict = {}
        best = BestIterate(nlp)
        counts = {"nit": 0}

        def fj(z):
            key = z.tobytes()
            if key not in cache:
                cache.clear()
                F, J = ev.values_and_jacobian(z, w)
                if not (np.all(np.isfinite(F)) and np.all(np.isfinite(J))):
                    raise NumericalFailure(z)
                cache[key] = (F, J)
                best.offer(z, F)
            return cache[key]

        D = nlp.typical()
        z0 = np.clip(np.asarray(nlp.z0, dtype=float), nlp.lbz, nlp.ubz)
        try:
            F0, _ = fj(z0)
        except NumericalFailure as exc:  # already NaN at the initial guess: nothing to iterate from
            where = locate_nonfinite(ev, exc.z, w)
            return self._partial(best, ev, "numerical", f"NaN or inf in the functionals at the initial guess: {where}", counts), True
        scale = self._scale(F0[0])
        eq = np.nonzero(nlp.lbg == nlp.ubg)[0]
        lo = np.nonzero((nlp.lbg != nlp.ubg) & np.isfinite(nlp.lbg))[0]
        hi = np.nonzero((nlp.lbg != nlp.ubg) & np.isfinite(nlp.ubg))[0]
        # SLSQP works in scaled variables ζ = z / D (D: typical magnitudes)
        G = lambda c: fj(c * D)  # noqa: E731
        cons = []
        if eq.size:
            cons.append({"type": "eq", "fun": lambda c: G(c)[0][1:][eq] - nlp.lbg[eq], "jac": lambda c: G(c)[1][1:][eq] * D})
        if lo.size:
            cons.append({"type": "ineq", "fun": lambda c: G(c)[0][1:][lo] - nlp.lbg[lo], "jac": lambda c: G(c)[1][1:][lo] * D})
        if hi.size:
            cons.append({"type": "ineq", "fun": lambda c: nlp.ubg[hi] - G(c)[0][1:][hi], "jac": lambda c: -G(c)[1][1:][hi] * D})

        def on_iter(ck, *_):
            counts["nit"] += 1
            if callback is not None:
                callback(ck * D)

        lbs, ubs = nlp.lbz / D, nlp.ubz / D
        bounds = list(zip(np.where(np.isfinite(lbs), lbs, None), np.where(np.isfinite(ubs), ubs, None)))
        try:
            # SLSQP's QPs are small and dense: BLAS threads only add overhead (8x CPU measured
            # on a loaded 2-core machine) and make results depend on the thread count.
            with warnings.catch_warnings(), threadpool_limits(limits=1, user_api="blas"):
                warnings.simplefilter("ignore", RuntimeWarning)
                res = minimize(
                    lambda c: G(c)[0][0] * scale,
                    z0 / D,
                    jac=lambda c: G(c)[1][0] * scale * D,
                    method="SLSQP",
                    bounds=bounds,
                    constraints=cons,
                    callback=on_iter,
                    options={"ftol": self.ftol, "maxiter": self.maxiter},
                )
        except KeyboardInterrupt:
            return self._partial(best, ev, "interrupted", "interrupted by the user (KeyboardInterrupt)", counts), False
        except NumericalFailure as exc:
            where = locate_nonfinite(ev, exc.z, w)
            return self._partial(best, ev, "numerical", f"NaN or inf in the functionals at an iterate: {where}", counts), False
        z = np.clip(res.x * D, nlp.lbz, nlp.ubz)
        F = ev.values(z, w)
        status = "converged" if res.success else ("max_iter" if res.status == 9 else "failed")
        return NLPResult(z, float(F[0]), bool(res.success), status, str(res.message), int(res.nit), ev.nfev, ev.njev), False

    def _scale(self, f0: float) -> float:
        if self.objective_scale != "auto":
            return float(self.objective_scale)
        return float(np.clip(1.0 / max(abs(f0), 1e-12), 1e-6, 1e6))

    @staticmethod
    def _partial(best: BestIterate, ev, status: str, message: str, counts) -> NLPResult:
        return NLPResult(best.z, best.f, False, status, message, counts["nit"], ev.nfev, ev.njev)


def _on_step_bound(z, lo, hi, nlp: NLP, D) -> bool:
    """Whether z rests on a face of the step-bound box that is not one of the NLP's own bounds."""
    tight = 1e-8 * D
    return bool(np.any((z - lo <= tight) & (lo > nlp.lbz)) or np.any((hi - z <= tight) & (hi < nlp.ubz)))
