"""IPOPT through CasADi's nlpsol, on the same compiled functionals as SLSQP."""

from __future__ import annotations

import casadi as ca
import numpy as np

from .base import NLP, NLPResult

__all__ = ["IPOPT"]

_SOLVERS: dict = {}


class IPOPT:
    """Interior-point NLP solver (CasADi's IPOPT with MUMPS).

    Parameters
    ----------
    tol : IPOPT's convergence tolerance.
    maxiter : iteration limit.
    hessian : "limited-memory" (quasi-Newton, default) or "exact" (AD of the sweep).
    """

    name = "ipopt"

    def __init__(self, tol: float = 1e-10, maxiter: int = 3000, hessian: str = "limited-memory"):
        if hessian not in ("limited-memory", "exact"):
            raise ValueError(f"IPOPT.hessian: got {hessian!r}; use 'limited-memory' or 'exact'.")
        self.tol, self.maxiter, self.hessian = float(tol), int(maxiter), hessian

    def _solver(self, ev) -> ca.Function:
        key = (ev.key, self.tol, self.maxiter, self.hessian)
        if key not in _SOLVERS:
            fun = ev.function
            z = ca.MX.sym("z", fun.size1_in(0))
            par = ca.MX.sym("par", fun.size1_in(1) + fun.size1_in(2))
            F = fun(z, par[: fun.size1_in(1)], par[fun.size1_in(1):])
            opts = {
                "ipopt.print_level": 0,
                "print_time": False,
                "ipopt.sb": "yes",
                "ipopt.tol": self.tol,
                "ipopt.max_iter": self.maxiter,
                "ipopt.hessian_approximation": self.hessian,
            }
            _SOLVERS[key] = ca.nlpsol("cpet_ipopt", "ipopt", {"x": z, "p": par, "f": F[0], "g": F[1:]}, opts)
        return _SOLVERS[key]

    def solve(self, nlp: NLP, callback=None) -> NLPResult:
        ev = nlp.evaluator
        solver = self._solver(ev)
        par = np.concatenate([ev.data, nlp.w])
        z0 = np.clip(np.asarray(nlp.z0, dtype=float), nlp.lbz, nlp.ubz)
        try:
            sol = solver(x0=z0, p=par, lbx=nlp.lbz, ubx=nlp.ubz, lbg=nlp.lbg, ubg=nlp.ubg)
        except KeyboardInterrupt:
            return NLPResult(z0, float(ev.values(z0, nlp.w)[0]), False, "interrupted", "interrupted by the user", 0, 0, 0)
        stats = solver.stats()
        z = np.clip(np.asarray(sol["x"]).reshape(-1), nlp.lbz, nlp.ubz)
        F = ev.values(z, nlp.w)
        ret = stats.get("return_status", "")
        success = bool(stats.get("success", False))
        if ret == "User_Requested_Stop":
            status = "interrupted"
        elif not np.all(np.isfinite(F)) or "Invalid_Number" in ret:
            status = "numerical"
        elif success:
            status = "converged"
        elif ret == "Maximum_Iterations_Exceeded":
            status = "max_iter"
        else:
            status = "failed"
        it = int(stats.get("iter_count", 0))
        nf = int(stats.get("n_call_nlp_f", 0)) if "n_call_nlp_f" in stats else it
        return NLPResult(z, float(F[0]), success, status, ret, it, nf, it)
