"""The Direct strategy: problems without continuous inequality constraints (or with constraints on
the control alone, imposed at the control nodes: ``cpet.control_constraints``), one NLP solve."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control_constraints import impose
from ..errors import OptionsError
from ..functionals import FunctionalSet
from .base import Context, Outcome, Strategy, judge, step_record
from .defect import corrected_targets

__all__ = ["Direct", "base_functionals"]


def base_functionals(layout, n_w: int = 0, w_names=()) -> tuple[FunctionalSet, object]:
    """A FunctionalSet with the standard constraints added, and the user's cost J."""
    fs = FunctionalSet(layout, n_w=n_w, w_names=tuple(w_names))
    J = fs.cost()
    fs.add_standard_constraints()
    return fs, J


@dataclass(frozen=True)
class Direct(Strategy):
    """No continuous inequality constraints: the cost, terminal equalities and canonical
    constraints in a single NLP solve."""

    name = "direct"
    max_corrections: int = 4

    def functionals(self, layout) -> FunctionalSet:
        """The cost and the standard constraints; a constraint on the control alone as rows at the
        control nodes (``cpet.control_constraints``), the only continuous constraints it takes."""
        fs, J = base_functionals(layout)
        fs.set_objective(J)
        left = impose(fs, fs.path_exprs())
        if left:
            names = [g.name for _, g, _ in left]
            raise OptionsError(
                f"strategy: the problem has continuous constraints {names}; 'direct' has no way to impose them. "
                "Use strategy='exact-penalty', 'penalty', 'transcription' or 'pointwise'."
            )
        return fs

    def run(self, ctx: Context) -> Outcome:
        """One NLP solve; when verify() finds a terminal target missed by the RK grid's own
        discretization error, the targets are shifted by the defect (``defect``) and the NLP
        resumed, up to ``max_corrections`` times."""
        w, data = np.zeros(0), np.array(ctx.data, dtype=float)
        res = ctx.solve_nlp(w, ctx.z0)
        ver = ctx.verify(res.z)
        ctx.record(step_record(ctx, {}, res, ver, None))
        for _ in range(self.max_corrections):
            if ver.max_violation <= ctx.tol or res.status.fatal:
                break
            shifted = corrected_targets(ctx, res.z, w, data, ver)
            if shifted is None:
                break
            data = shifted
            res = ctx.solve_nlp(w, res.z, data=data)
            ver = ctx.verify(res.z)
            ctx.record(step_record(ctx, {"defect_corrected": True}, res, ver, None))
        status, message = judge(res, ver, ctx.tol)
        return Outcome(res.z, w, status, message)
