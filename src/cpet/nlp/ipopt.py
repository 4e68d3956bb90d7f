"""IPOPT through CasADi's nlpsol, on the SX graph of the same compiled functionals as SLSQP.

IPOPT sees the scaled NLP in ζ = z / D (D: the typical magnitude of each z entry,
``NLP.typical()``, as SLSQP uses it), so that a switching-time variable θ of order T and a
control of order 1e-3 reach the interior-point method with steps of comparable size.
Derivatives all come from the evaluator's inlined SX graph of the sweep (``cpet.evaluate``):

* gradient and constraint Jacobian by reverse-mode AD, the discrete costate sweep
  (Theorems 3.3, 4.3, 5.1) that SLSQP uses;
* the Hessian of the Lagrangian σ∇²F0 + Σ λ_i ∇²F_i by forward-over-reverse AD of the same
  graph (the second-order adjoint of the step map), its upper triangle built once per
  structure and handed to nlpsol (``hess_lag``), by default (``hessian="auto"``) up to
  ``EXACT_MAX_NZ`` decisions; above, and with ``hessian="limited-memory"``, IPOPT's L-BFGS
  approximation instead.

Warm start: a solve whose NLP carries the multipliers of its start (``NLP.lam_z0``,
``NLP.lam_g0``, which ``SolveContext`` passes on when an outer step resumes from the point
the previous step returned) runs IPOPT with ``warm_start_init_point`` and a small initial
barrier parameter, so the continuation's later, slightly changed NLPs start near the central
path instead of from the far interior.

A trial point at which the sweep overflows (NaN or inf in F) is an evaluation error to
IPOPT: its line search cuts the step back, and the solve goes on.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import interrupts
from ..errors import OptionsError
from ..hessian import lagrangian_hessian
from .base import NLP, NLPBackend, NLPResult, NLPStatus, fixed_result

__all__ = ["IPOPT"]

_DERIVATIVES: dict = {}   # structure key -> [nlp dict (MX), {grad_f, jac_g}, hess_lag, nlp dict (SX)]
_SOLVERS: dict = {}
HESSIANS = ("auto", "exact", "limited-memory")
#: ``hessian="auto"``: the exact Hessian up to this many decision variables, IPOPT's limited-memory
#: one above.  The single-shooting Hessian is dense and its interval-wise assembly costs about
#: p·n_z² per call: on teo-free (benchmarks/scaling.py) the exact path took 1.4 / 9.8 / 88 s at
#: n_z = 160 / 320 / 640 where the limited-memory one took 0.29 / 0.56 / 1.1 s.
EXACT_MAX_NZ = 200
#: IPOPT's options of a warm start: the given point and multipliers are kept (pushed off the
#: bounds by at most 1e-9) and the barrier parameter starts small.
WARM = {"warm_start_init_point": "yes", "warm_start_bound_push": 1e-9, "warm_start_bound_frac": 1e-9,
        "warm_start_slack_bound_push": 1e-9, "warm_start_slack_bound_frac": 1e-9,
        "warm_start_mult_bound_push": 1e-9, "mu_init": 1e-6}


@dataclass(frozen=True, repr=False)
class IPOPT(NLPBackend):
    """Interior-point NLP solver (CasADi's IPOPT with MUMPS).

    Parameters
    ----------
    tol : IPOPT's convergence tolerance on its scaled NLP error (IPOPT's default 1e-8; the exact
        penalty's ε^(−α) amplifies round-off in the gradient, so tighter values are rarely met).
    maxiter : iteration limit of one NLP solve (an outer loop goes on from where it stopped).
    hessian : "exact" (forward-over-reverse AD of the sweep), "limited-memory" (IPOPT's
        quasi-Newton approximation) or "auto" (default: exact up to ``EXACT_MAX_NZ`` decision
        variables, limited-memory above).
    warm_start : start from the multipliers of the previous outer step when the NLP carries them.
    """

    name = "ipopt"
    tol: float = 1e-8
    maxiter: int = 1000
    hessian: str = "auto"
    warm_start: bool = True

    def __post_init__(self):
        if self.hessian not in HESSIANS:
            raise OptionsError(f"IPOPT.hessian: got {self.hessian!r}; use one of {HESSIANS}.")
        if isinstance(self.tol, bool) or not isinstance(self.tol, (int, float)) or not self.tol > 0:
            raise OptionsError(f"IPOPT.tol: got {self.tol!r}; give a positive number such as 1e-8.")
        if isinstance(self.maxiter, bool) or not isinstance(self.maxiter, int) or self.maxiter < 1:
            raise OptionsError(f"IPOPT.maxiter: got {self.maxiter!r}; give a whole number ≥ 1.")
        if not isinstance(self.warm_start, bool):
            raise OptionsError(f"IPOPT.warm_start: got {self.warm_start!r}; give True or False.")
        object.__setattr__(self, "tol", float(self.tol))

    def hessian_for(self, n_z: int, dense: bool = True) -> str:
        """The Hessian IPOPT uses on an NLP of ``n_z`` decisions: "exact" or "limited-memory" (with
        "auto", a sparse Hessian, as of multiple shooting, is exact at every size)."""
        if self.hessian == "auto":
            return "exact" if n_z <= EXACT_MAX_NZ or not dense else "limited-memory"
        return self.hessian

    def _solver(self, ev, warm: bool, maxiter: int, hessian: str):
        key = (ev.key, self.tol, maxiter, hessian, warm)
        if key not in _SOLVERS:
            nlp, derivatives = _derivatives(ev, hessian == "exact")
            opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "show_eval_warnings": False,
                    "ipopt.tol": self.tol, "ipopt.max_iter": maxiter,
                    "ipopt.hessian_approximation": hessian, **derivatives}
            if warm:
                opts.update({f"ipopt.{k}": v for k, v in WARM.items()})
            stop = _StopOnCtrlC(nlp["x"].numel(), nlp["g"].numel(), nlp["p"].numel())
            opts["iteration_callback"] = stop
            _SOLVERS[key] = (ca.nlpsol("cpet_ipopt", "ipopt", nlp, opts), stop)
        return _SOLVERS[key]

    def solve(self, nlp: NLP, callback=None) -> NLPResult:
        """IPOPT on ``nlp`` in the scaled variables ζ = z / D (the solver is built once per structure)."""
        fixed = fixed_result(nlp)
        if fixed is not None:
            return fixed
        ev = nlp.evaluator
        D = nlp.typical()
        warm = self.warm_start and nlp.lam_z0 is not None and nlp.lam_g0 is not None
        hessian = self.hessian_for(ev.function.size1_in(0), getattr(ev, "dense_hessian", True))
        solver, stop = self._solver(ev, warm, nlp.iterations(self.maxiter), hessian)
        data = ev.data if nlp.data is None else nlp.data
        par = np.concatenate([data, nlp.w, D])
        z0 = np.clip(np.asarray(nlp.z0, dtype=float), nlp.lbz, nlp.ubz)
        args = dict(x0=z0 / D, p=par, lbx=nlp.lbz / D, ubx=nlp.ubz / D, lbg=nlp.lbg, ubg=nlp.ubg)
        if warm:
            args.update(lam_x0=np.asarray(nlp.lam_z0) * D, lam_g0=nlp.lam_g0)
        stop.last = None
        try:
            sol = solver(**args)
        except KeyboardInterrupt:
            sol = None
        stats = solver.stats()
        it = int(stats.get("iter_count", 0))
        if sol is None or interrupts.requested():
            # CasADi turns a KeyboardInterrupt inside an evaluation into a failed evaluation, and IPOPT
            # goes on; the iteration callback ends it at the next iteration.  Keep its last iterate.
            z = z0 if stop.last is None else np.clip(stop.last * D, nlp.lbz, nlp.ubz)
            return NLPResult(z, float(nlp.values(z)[0]), NLPStatus.INTERRUPTED, "interrupted by the user", it, it, it)
        z = np.clip(np.asarray(sol["x"]).reshape(-1) * D, nlp.lbz, nlp.ubz)
        F = nlp.values(z)
        ret = stats.get("return_status", "")
        nf = int(stats.get("n_call_nlp_f", it))
        nj = int(stats.get("n_call_nlp_grad_f", it))
        lam_z = np.asarray(sol["lam_x"]).reshape(-1) / D
        lam_g = np.asarray(sol["lam_g"]).reshape(-1)
        return NLPResult(z, float(F[0]), _status(ret, F), f"IPOPT: {ret}", it, nf, nj, lam_z, lam_g,
                         exact_hessian=hessian == "exact")


def _derivatives(ev, exact: bool) -> tuple[dict, dict]:
    """The scaled NLP {x: ζ, p: (data, w, D), f, g} for nlpsol and its derivative functions (built
    once per structure; the Hessian only when asked for).

    The NLP handed to nlpsol calls the evaluator's compiled function as one node (MX): nlpsol then
    builds in milliseconds, where the inlined SX graph of the sweep took it seconds (6.3 s per
    solver on a 32-state system with 400 RK steps).  The derivatives come from the inlined SX graph."""
    key = ev.key
    if getattr(ev, "graph_derivatives", False):
        return _graph_nlp(ev), {}
    if key not in _DERIVATIVES:
        fun = ev.function
        nz, nd, nw = fun.size1_in(0), fun.size1_in(1), fun.size1_in(2)
        zeta, par = ca.SX.sym("zeta", nz), ca.SX.sym("par", nd + nw + nz)
        F = fun(par[nd + nw:] * zeta, par[:nd], par[nd:nd + nw])
        f, g = F[0], F[1:]
        grad_f = ca.Function("cpet_grad_f", [zeta, par], [f, ca.densify(ca.gradient(f, zeta))])
        jac_g = ca.Function("cpet_jac_g", [zeta, par], [g, ca.jacobian(g, zeta)])
        _DERIVATIVES[key] = [_mx_nlp(fun), {"grad_f": grad_f, "jac_g": jac_g}, None, {"x": zeta, "p": par, "f": f, "g": g}]
    entry = _DERIVATIVES[key]
    if exact and entry[2] is None:
        entry[2] = _hess_lag(ev, entry[3])
    derivatives = dict(entry[1], **({"hess_lag": entry[2]} if exact else {}))
    return entry[0], derivatives


def _graph_nlp(ev) -> dict:
    """The scaled NLP as one MX graph of the evaluator's function, for nlpsol to differentiate
    itself (its gradient, Jacobian and exact Hessian keep the graph's sparsity)."""
    if ev.key not in _DERIVATIVES:
        _DERIVATIVES[ev.key] = [_mx_nlp(ev.function)]
    return _DERIVATIVES[ev.key][0]


def _mx_nlp(fun: ca.Function) -> dict:
    """{x: ζ, p: (data, w, D), f, g} of nlpsol, F(D·ζ, data, w) as one call of ``fun`` (MX)."""
    nz, nd, nw = fun.size1_in(0), fun.size1_in(1), fun.size1_in(2)
    zm, pm = ca.MX.sym("zeta", nz), ca.MX.sym("par", nd + nw + nz)
    Fm = fun(pm[nd + nw:] * zm, pm[:nd], pm[nd:nd + nw])
    return {"x": zm, "p": pm, "f": Fm[0], "g": Fm[1:]}


def _hess_lag(ev, nlp: dict) -> ca.Function:
    """nlpsol's hess_lag (ζ, par, σ, λ) -> triu ∇²_ζ L: D ∇²_z L D from the interval-wise second-order
    adjoint (``cpet.hessian``), or twice-differentiated inlined SX where that does not apply."""
    H = lagrangian_hessian(ev.fs)
    if H is None:
        sigma, lam = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", nlp["g"].sparsity())
        lagrangian = sigma * nlp["f"] + (ca.dot(lam, nlp["g"]) if nlp["g"].numel() else 0)
        return ca.Function("cpet_hess_lag", [nlp["x"], nlp["p"], sigma, lam],
                           [ca.triu(ca.hessian(lagrangian, nlp["x"])[0])])
    nz, nd, nw = nlp["x"].numel(), ev.fs.n_data, ev.fs.n_w
    zeta, par = ca.MX.sym("zeta", nz), ca.MX.sym("par", nlp["p"].numel())
    sigma, lam = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", nlp["g"].numel())
    D = par[nd + nw:]
    Hz = H(D * zeta, par[:nd], par[nd:nd + nw], sigma, lam)
    return ca.Function("cpet_hess_lag", [zeta, par, sigma, lam], [ca.triu(Hz * ca.mtimes(D, D.T))])


class _StopOnCtrlC(ca.Callback):
    """IPOPT's iteration callback: keeps the current iterate and asks IPOPT to stop once a Ctrl-C
    has ended the run (``cpet.interrupts``)."""

    def __init__(self, nx: int, ng: int, npar: int):
        ca.Callback.__init__(self)
        self.sizes = {"x": nx, "f": 1, "g": ng, "lam_x": nx, "lam_g": ng, "lam_p": npar}
        self.last = None
        self.construct("cpet_ipopt_stop", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "stop"

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.sizes.get(ca.nlpsol_out(i), 0), 1)

    def eval(self, arg):
        self.last = np.asarray(arg[0], dtype=float).reshape(-1)
        return [1 if interrupts.requested() else 0]


def _status(ret: str, F: np.ndarray) -> NLPStatus:
    """IPOPT's return status as an NLPStatus: only Solve_Succeeded is CONVERGED; IPOPT's
    acceptable level (a looser tolerance met over several iterations) is ACCEPTABLE."""
    if ret == "User_Requested_Stop":
        return NLPStatus.INTERRUPTED
    if not np.all(np.isfinite(F)) or "Invalid_Number" in ret:
        return NLPStatus.NUMERICAL
    if ret == "Solve_Succeeded":
        return NLPStatus.CONVERGED
    if ret == "Solved_To_Acceptable_Level":
        return NLPStatus.ACCEPTABLE
    if ret == "Maximum_Iterations_Exceeded":
        return NLPStatus.MAX_ITER
    return NLPStatus.FAILED
