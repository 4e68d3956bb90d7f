"""Robot (unicycle) minimum time, thesis Problem E3 (Ch. 3).

    x' = v cos φ,  y' = v sin φ,  φ' = ω,  v = 1,  |ω| ≤ 1
    from (4, 0, π/2) to (x, y) = (0, 0), final heading free; minimize T.

Exact optimum: a left arc of angle 1.91063 followed by a straight line of
length 2√2, T* = 1.91063 + 2.82843 = 4.73906 (problems.md, Ch. 3).
"""

from __future__ import annotations

import numpy as np

from ..grid import ControlGrid
from ..problem import Problem
from .base import Example




def arc_angle() -> float:
    """Angle of the initial unit-radius left arc of the time-optimal path.

    Turning left from (4, 0) heading north on the unit circle centred at (3, 0),
    the tangent from the origin to that circle has length √(3² − 1) = 2√2 and the
    arc swept until the tangent point is π − acos(1/3) = 1.9106332...
    """
    return float(np.pi - np.arccos(1.0 / 3.0))


def robot_min_time(*, T_max: float = 10.0, start=(4.0, 0.0, np.pi / 2), target=(0.0, 0.0)) -> Problem:
    """Problem E3: the unicycle's minimum time to the target (final heading free)."""
    return Problem(
        states=["x", "y", "phi"],
        controls=["omega"],
        dynamics=lambda t, x, u, p: [np.cos(x[2]), np.sin(x[2]), u[0]],
        x0=start,
        T=(0.1, T_max),
        T_guess=5.0,
        control_bounds=(-1.0, 1.0),
        terminal={"x": target[0], "y": target[1]},
        terminal_cost=lambda T, x, p: T,
        name="robot-min-time",
    )


EXAMPLES = (
    Example(
        name="robot-min-time",
        summary="unicycle minimum time to the origin, |ω| ≤ 1",
        source="thesis Problem E3 (Ch. 3), T* = 4.7391",
        factory=robot_min_time,
        thesis_value=4.7391,
        reference_value=float(arc_angle() + 2 * np.sqrt(2)),
        reference_source="analytic: arc π − acos(1/3) + line 2√2",
        grid=ControlGrid(p=4),
        guess=1.0,
    ),
)
