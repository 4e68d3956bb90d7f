"""The local smoothing of a constraint g ≤ 0 used by transcription and penalty.

    L_ε(g) = 0                 g < −ε
             (g + ε)² / (4ε)    −ε ≤ g ≤ ε           (2.8), (4.21)
             g                 g > ε

L_ε is C¹, non-negative, and vanishes exactly where g < −ε.
"""

from __future__ import annotations

import casadi as ca

__all__ = ["smoothed"]


def smoothed(g, eps):
    """L_ε(g) of (2.8)/(4.21) as an SX expression (ε may be a symbol)."""
    middle = (g + eps) ** 2 / (4 * eps)
    return ca.if_else(g < -eps, 0, ca.if_else(g > eps, g, middle))
