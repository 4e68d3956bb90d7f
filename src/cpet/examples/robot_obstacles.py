"""Robot obstacle avoidance, thesis Ch. 3.4 (maxmin, Algorithm 3.1).

The unicycle of Problem E3 (``robot-min-time``) must reach (0, 0) within the time
budget T ≤ 1.05 T* while keeping the largest possible distance δ from obstacles:

    maximize δ  s.t.  ‖(x, y)(t) − c_j‖ ≥ δ  for all t,  T ≤ (1 + α) T*     (3.66)-(3.68)

One obstacle at (1.78682, 0.63301), thesis δ = 0.49539; two obstacles (add
(3.8, 0.85)), thesis δ = 0.0996.  The clearance is the distance ‖(x, y) − c_j‖
(the thesis writes the squared form (3.66); the maximizer is the same).
T* is computed by solving ``robot-min-time`` (p = 4), unless given.
Independent ceilings (fine collocation, continuous ω): 0.5563 and 0.1681.
"""

from __future__ import annotations

import functools

import numpy as np

from ..grid import ControlGrid
from ..maxmin import Clearance, MaxMin, MaxminPlan
from ..problem import Problem
from .base import Example

OBSTACLES = ((1.78682, 0.63301), (3.8, 0.85))
START = (4.0, 0.0, np.pi / 2)


@functools.lru_cache(maxsize=None)
def min_time() -> tuple[float, object]:
    """(T*, Solution) of robot-min-time (Problem E3), solved once per process."""
    from .robot import EXAMPLES as E
    from ..solve import solve

    ex = E[0]
    sol = solve(ex.problem(), ex.grid, None, "slsqp", guess=ex.guess, starts="single")
    return float(sol.switching_times[-1]), sol


def robot_obstacles(*, n_obstacles: int = 1, alpha: float = 0.05, T_star: float | None = None,
                    obstacles=None) -> MaxMin:
    """The maxmin robot problem with ``n_obstacles`` of OBSTACLES (or the given centres)."""
    from ..errors import ProblemError

    centres = tuple(OBSTACLES[:n_obstacles] if obstacles is None else obstacles)
    if not centres or any(len(c) != 2 for c in centres):
        raise ProblemError("obstacles: give one or more (x, y) centres, or n_obstacles in {1, 2}.")
    if not alpha >= 0:
        raise ProblemError(f"alpha: got {alpha}; the time allowance must be ≥ 0 (0.05 is the thesis' 5%).")
    T_star = min_time()[0] if T_star is None else float(T_star)
    budget = (1.0 + alpha) * T_star
    pb = Problem(
        states=["x", "y", "phi"], controls=["omega"],
        dynamics=lambda t, x, u, p: [np.cos(x[2]), np.sin(x[2]), u[0]],
        x0=START, T=(0.5 * T_star, budget), T_guess=budget, control_bounds=(-1.0, 1.0),
        terminal={"x": 0.0, "y": 0.0}, name=f"robot-{len(centres)}-obstacle",
    )
    clear = [Clearance(f"obstacle{j + 1}", _distance(c)) for j, c in enumerate(centres)]
    return MaxMin(pb, clear, delta_bounds=(-10.0, 10.0))


def _distance(c):
    return lambda t, x, u, p: np.sqrt((x[0] - c[0]) ** 2 + (x[1] - c[1]) ** 2)


def guesses():
    """Starting controls: the time-optimal control re-gridded, and the constants ±0.5, 1.0."""
    sol = min_time()[1]
    return [("min-time", sol.control_function()), ("omega=1", 1.0), ("omega=0.5", 0.5)]


def algorithm_3_1(delta2: float, c0: float) -> dict:
    """The bisection settings of the robot examples: δ1 = 0, first trial δ2, bracketing step c0, rtol 1e-4."""
    return {"delta1": 0.0, "delta2": delta2, "c0": c0, "rtol": 1e-4}


EPIGRAPH_REFINE = 4


def plan(options: dict, *, delta2: float, c0: float, method: str = "bisection") -> MaxminPlan:
    """Both methods from every start (``guesses``); the warm epigraph on an RK grid
    ``EPIGRAPH_REFINE`` times finer (see ``MaxminPlan.epigraph_refine``); ``method``: the pipeline
    (``MaxminPlan.method``)."""
    return MaxminPlan(starts=tuple(guesses()), bisection=algorithm_3_1(delta2, c0), epigraph_each_start=True,
                      epigraph_refine=EPIGRAPH_REFINE, method=method)


def _reference(n):
    return {1: 0.5563, 2: 0.1681}[n]


EXAMPLES = (
    Example(
        name="robot-one-obstacle",
        summary="unicycle: maximize the distance from one obstacle, T ≤ 1.05 T*",
        source="thesis Ch. 3.4.1, Algorithm 3.1, δ = 0.49539",
        factory=robot_obstacles, thesis_value=0.49539, reference_value=0.5563,
        reference_source="fine collocation, continuous ω, T = 1.05 T* (problems.md)",
        sense="max", grid=ControlGrid(p=20), options={"n_obstacles": 1},
        maxmin=functools.partial(plan, delta2=0.3, c0=0.2, method="epigraph-first"), fast=False,
    ),
    Example(
        name="robot-two-obstacles",
        summary="unicycle: maximize the distance from two obstacles, T ≤ 1.05 T*",
        source="thesis Ch. 3.4.2, Algorithm 3.1, δ = 0.0996",
        factory=robot_obstacles, thesis_value=0.0996, reference_value=0.1681,
        reference_source="fine collocation, continuous ω, T = 1.05 T* (problems.md)",
        sense="max", grid=ControlGrid(p=20), options={"n_obstacles": 2},
        maxmin=functools.partial(plan, delta2=0.05, c0=0.05), fast=False,
    ),
)
