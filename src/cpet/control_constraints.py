"""Continuous constraints on the control alone, imposed exactly at the control nodes.

A continuous constraint g(t, x, u, p) ≤ 0 that depends on neither t nor x (a thrust magnitude
u1² + u2² − 1 ≤ 0, a shared budget u1 + u2 − c ≤ 0) holds at every instant exactly when it holds
at every value the control takes.  With piecewise-constant controls u(t) = σ_k on interval k
(3.11), g(u(t), p) ≤ 0 for all t is the same as g(σ_k, p) ≤ 0 for k = 1..p: p algebraic NLP rows
(``FunctionalSet.add_nodewise``) instead of a continuous constraint, so no smoothing, penalty or
continuation is needed for it and no margin: the bounds on σ of (3.12) are the special case
g = u − u_max.  A piecewise-linear control runs between neighbouring nodes, where the node rows
are exact when g is convex along the segment, its largest value then at an end: cpet takes g
affine in u, or quadratic in u with a constant positive semidefinite Hessian (u1² + u2² − 1);
any other constraint nonlinear in u stays continuous there.

verify() checks every constraint, these included, on its dense grid.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from . import trace

__all__ = ["at_nodes", "impose", "node_imposed"]


def node_imposed(problem, family, g) -> bool:
    """Whether the continuous constraint ``g`` is imposed exactly at the control nodes (module docstring)."""
    t, x, u, p = ca.SX.sym("t"), ca.SX.sym("x", problem.n), ca.SX.sym("u", problem.r), ca.SX.sym("p", len(problem.params))
    expr = trace.symbolic(g.fun, (t, trace.as_array(x), trace.as_array(u), trace.as_array(p)), 1, f"path[{g.name}]")
    return _exact_at_nodes(expr, ca.vertcat(t, x), u, family)


def _exact_at_nodes(expr, tx, u, family) -> bool:
    """Whether g(u, ...) ≤ 0 at the nodes is g ≤ 0 at every instant: ``expr`` free of (t, x) ``tx``, and
    piecewise-constant controls, or ``expr`` convex along a piecewise-linear segment."""
    if ca.depends_on(expr, tx) or not ca.depends_on(expr, u):
        return False
    return family.name == "constant" or _convex_quadratic(expr, u)


def _convex_quadratic(expr, u) -> bool:
    """Whether ``expr`` is affine in u, or quadratic with a constant positive semidefinite Hessian."""
    H = ca.hessian(expr, u)[0]
    if ca.symvar(H):
        return False
    values = np.linalg.eigvalsh(np.asarray(ca.evalf(H), dtype=float)) if H.nnz() else np.zeros(1)
    return bool(values.min() >= -1e-12 * max(1.0, np.abs(values).max()))


def at_nodes(problem, family) -> list[int]:
    """Indices of the path constraints imposed at the control nodes."""
    return [i for i, g in enumerate(problem.path) if node_imposed(problem, family, g)]


def impose(fs, exprs: list) -> list[tuple]:
    """Add the node-imposed constraints' expressions ``exprs[i]`` (one per path constraint, traced in
    ``fs``'s symbols, margins included) to ``fs`` as nodewise rows ``expr ≤ 0``; return (i, g_i, exprs[i])
    of the others, for the strategy's continuous treatment."""
    pb, tx = fs.layout.problem, ca.vertcat(fs.t, fs.x)
    nodes = [i for i, expr in enumerate(exprs) if _exact_at_nodes(expr, tx, fs.u, fs.layout.family)]
    for i in nodes:
        fs.add_nodewise(f"nodes[{pb.path[i].name}]", exprs[i])
    return [(i, g, exprs[i]) for i, g in enumerate(pb.path) if i not in nodes]
