"""The screened inner check: verify() in full only where its answer decides the outer loop.

An outer loop judges every NLP solve with verify() (``cpet.verify``).  Most of that cost is the
dense check — every continuous constraint at 10⁴ points per unit of scaled time with its
between-sample bound (Lemma 3.1, ``cpet.bounds``) — not the DOP853 re-simulation.  The screen
re-simulates exactly as verify() does (the same integrator and tolerances, so the cost, the
terminal errors, the canonical constraints and the waypoints are verify()'s own numbers) and
checks the path constraints on every ``STRIDE``-th point of verify()'s dense grid, refined to the
dense grid in every cell that may hold the maximum:

    a cell [s_j, s_j+1] is refined when  max(g(s_j), g(s_j+1)) + D ≥ M,

M the largest screened value of g over all intervals and D the interval's largest second
difference |g(s_j+1) − 2 g(s_j) + g(s_j−1)| — eight times the linear-interpolation error
M2 Δ²/8 that D estimates (the same assumption as the certificate's: |g̈| does not peak between
samples).  The screened maximum is then the dense grid's maximum, at the same point (where the
assumption fails it is lower, never higher: the screened points are dense points).  A cell
with a non-finite value, and every interval with fewer than three screened points, is sampled
in full.

:class:`ScreenedJudge` is the judge of a solve with ``inner_check="screened"``.  The screened points
are verify()'s own dense points on verify()'s own re-simulation, so the screen's largest violation
never exceeds verify()'s: a step the screen finds violated beyond tol, verify() rejects too, and
it gets the screened record (no between-sample bound: its ``bound`` is NaN, ``order`` 0).  A step
the screen accepts gets verify()'s full record, the dense check run on the same re-simulation:
it is accepted only once the full certificate agrees (a violation within a window narrower than
the screen's spacing is found there), and the final Solution's verification is always the full
certificate (``ScreenedJudge.certify``).

A looser re-simulation (rtol 1e-7) would not pay here: the screen's numbers would no longer be
verify()'s, so a rejection would need a safety margin, and every accepted step would be
re-simulated twice; the dense check, not the integration, is what the screen saves.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .nlp.slsqp import single_blas_thread
from .verification import ConstraintCheck, Verification
from .verify import Resimulation, _worse, certify, checked, path_values, resimulate

__all__ = ["screen", "ScreenedJudge", "STRIDE", "INNER_CHECKS"]

STRIDE = 10           # the screen samples every STRIDE-th point of verify()'s dense grid
INNER_CHECKS = ("screened", "full")


def screen(resim: Resimulation) -> Verification:
    """The screened record of a re-simulation (module docstring): verify()'s numbers, the path
    constraints' maxima found on the refined sparse grid, no between-sample bound."""
    if resim.failed is not None:
        return resim.failed
    pb = resim.problem
    worst = {g.name: ConstraintCheck(-math.inf, math.nan) for g in pb.path}
    for k, ts, G in _refined(resim):
        for i, g in enumerate(pb.path):
            worst[g.name] = _worse(worst[g.name], G[i], ts, k)
    method = f"{resim.settings.method}, screened (every {STRIDE}th dense point, refined near the maximum)"
    return checked(replace(resim, settings=replace(resim.settings, method=method)), worst)


def _controls(resim: Resimulation, pc, ts: np.ndarray) -> np.ndarray:
    """u at times ts of piece pc (r × len(ts)): the family's stage on interval k, as
    ``ControlFamily.on_interval`` gives it point by point, on all points at once."""
    family, sig = resim.layout.family, resim.sig
    left, right = sig[pc.k], sig[family.right_index(pc.k)]
    width = pc.t1 - pc.t0 if pc.t1 > pc.t0 else 1.0
    u = family.stage(left[:, None], right[:, None], ((ts - pc.t0) / width)[None, :])
    return np.broadcast_to(np.asarray(u, dtype=float), (left.size, ts.size))


def _values(resim: Resimulation, parts: list) -> list:
    """Every path constraint's g (m × len(ts)) at the times ts of each (piece, ts) of ``parts``, as
    verify() evaluates it, in one call of each g over all the points."""
    pb = resim.problem
    if not parts:
        return []
    ts = np.concatenate([t for _, t in parts])
    X = np.concatenate([pc.sol(t)[:pb.n] for pc, t in parts], axis=1)
    U = np.concatenate([_controls(resim, pc, t) for pc, t in parts], axis=1)
    G = np.stack([path_values(g.fun, ts, X, U, resim.params) for g in pb.path])
    return np.split(G, np.cumsum([t.size for _, t in parts])[:-1], axis=1)


def _refined(resim: Resimulation):
    """(k, t, g) of every interval: the screened points with the refined cells merged in, in time order."""
    if not resim.problem.path or not resim.pieces:
        return
    N = resim.per_interval
    coarse = np.unique(np.r_[np.arange(0, N, STRIDE), N - 1])
    grids = [np.linspace(pc.t0, pc.t1, N) for pc in resim.pieces]
    screened = _values(resim, [(pc, ts[coarse]) for pc, ts in zip(resim.pieces, grids)])
    top = np.max([np.max(G, axis=1) for G in screened], axis=0)     # M of each constraint (NaN stays)
    extra = [_cells(G, top, coarse, N) for G in screened]
    more = iter(_values(resim, [(pc, ts[e]) for pc, ts, e in zip(resim.pieces, grids, extra) if e.size]))
    for pc, ts, G, e in zip(resim.pieces, grids, screened, extra):
        if e.size == 0:
            yield pc.k, ts[coarse], G
            continue
        idx = np.concatenate([coarse, e])
        order = np.argsort(idx, kind="stable")
        yield pc.k, ts[idx[order]], np.concatenate([G, next(more)], axis=1)[:, order]


def _cells(G: np.ndarray, top: np.ndarray, coarse: np.ndarray, N: int) -> np.ndarray:
    """Dense-grid indices (not screened) of the cells of one interval that may hold the maximum."""
    if coarse.size < 3 or not np.isfinite(G).all() or not np.isfinite(top).all():
        return np.setdiff1d(np.arange(N), coarse)
    D = np.max(np.abs(G[:, 2:] - 2 * G[:, 1:-1] + G[:, :-2]), axis=1)
    upper = np.maximum(G[:, 1:], G[:, :-1]) + D[:, None]
    cells = np.flatnonzero(np.any(upper >= top[:, None], axis=0))
    if cells.size == 0:
        return np.zeros(0, dtype=int)
    return np.concatenate([np.arange(coarse[j] + 1, coarse[j + 1]) for j in cells])


class ScreenedJudge:
    """The judge of an outer loop with the screen (module docstring); ``certify(z)`` is verify()'s
    full record of z, computed once per z."""

    def __init__(self, problem, layout, *, points_per_unit: int = 10_000, tol: float = 1e-6):
        self.problem, self.layout, self.points_per_unit, self.tol = problem, layout, int(points_per_unit), float(tol)
        self._last: tuple | None = None      # (z, Resimulation, full record or None)

    def _resimulation(self, z) -> Resimulation:
        z = np.array(z, dtype=float)
        if self._last is not None and np.array_equal(self._last[0], z):
            return self._last[1]
        resim = resimulate(self.problem, self.layout, z, points_per_unit=self.points_per_unit, tol=self.tol)
        self._last = (z, resim, None)
        return resim

    def __call__(self, z) -> Verification:
        """The screened record of z when it finds z violated beyond tol, else verify()'s full record."""
        with single_blas_thread():
            rec = screen(self._resimulation(z))
        if rec.ok and not rec.max_violation > self.tol:
            return self.certify(z)
        return rec

    def certify(self, z) -> Verification:
        """verify()'s full record of z (the same numbers and fields as ``cpet.verify.verify``)."""
        with single_blas_thread():
            resim = self._resimulation(z)
            if self._last[2] is None:
                self._last = (self._last[0], resim, certify(resim))
        return self._last[2]
