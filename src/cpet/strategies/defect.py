"""Terminal defect correction: the NLP's terminal targets shifted by the RK grid's discretization error.

The NLP integrates with a fixed-step Runge–Kutta grid; verify() re-simulates the same
control with DOP853 on a dense grid.  Where the right-hand side is stiff, kinked or
discontinuous the two trajectories end apart by a defect d = x_dense(T) − x_grid(T) that is
larger than the feasibility tolerance, so a control that meets x_j(T) = target_j on the RK
grid misses it in truth — and no penalty or transcription parameter can change that.  The
NLP's target is then set to target_j − d_j (the targets are data of the compiled sweep,
nothing is rebuilt), so the next solve lands the accurate trajectory on the true target.
d is measured afresh at every correction, against the Problem's own target, so repeated
corrections converge to the shift that cancels the discretization error; verify() still
judges the true target.
"""

from __future__ import annotations

import logging

import numpy as np

log = logging.getLogger(__name__)

__all__ = ["correct_terminal_targets"]


def correct_terminal_targets(run, z, w, ver) -> bool:
    """Shift the terminal targets of ``run``'s NLP by the defect of ``z`` (module docstring).

    Acts on each terminal equality j whose re-simulated error exceeds ``run.tol`` while the
    defect |d_j| exceeds tol/2 (the discretization, not the NLP, misses it).  Returns whether
    a target moved by more than tol/10 (False: nothing left to correct this way).
    """
    ev, pb = run.evaluator, run.problem
    errors = ver.get("terminal_errors", {})
    if not ver.get("ok", True) or not errors or max(abs(e) for e in errors.values()) <= run.tol:
        return False
    _, X, _ = ev.trajectory(z, w)
    x_dense, n, moved = np.asarray(ver["x_final"], dtype=float), pb.n, False
    for j, name in enumerate(ev.fs.target_names):
        i = pb.states.index(name)
        d = x_dense[i] - X[i, -1]
        if abs(errors.get(name, 0.0)) <= run.tol or abs(d) <= 0.5 * run.tol:
            continue
        shifted = pb.terminal[name] - d
        if abs(ev.data[n + 1 + j] - shifted) > 0.1 * run.tol:
            ev.data[n + 1 + j] = shifted
            moved = True
    if moved:
        log.info("terminal targets shifted by the RK grid's defect: errors %s", errors)
    return moved
