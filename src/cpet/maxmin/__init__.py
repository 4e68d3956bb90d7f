"""Maxmin optimal control, thesis Chapter 3 (Problem P3).

Two independent methods return a Solution whose ``cost`` is δ, whose ``maxmin`` report
holds the achieved clearances, and whose ``max_violation`` counts the clearances against
the reported δ as well as the hard constraints:

* :func:`bisection` — the thesis' Algorithm 3.1 (``bisection.py``);
* :func:`epigraph` — δ a system parameter, maximize δ subject to δ − g_i ≤ 0 for all t
  (``epigraph.py``);
* :func:`grid_epigraph` — the epigraph form at the RK grid points on IPOPT with the exact
  Hessian (``grid_epigraph.py``), a fast start for :func:`confirm_bisection`.

:func:`solve_maxmin` runs both from several starts (``starts.py``).
"""

from .bisection import ViolationAvoidance, bisection, confirm_bisection, resume_bisection, resume_if_beaten
from .epigraph import epigraph, initial_clearance
from .grid_epigraph import GridEpigraph, grid_epigraph
from .problem import PREFIX, Clearance, MaxMin
from .report import clearance_report, hard_violation
from .starts import METHODS, MaxminPlan, MaxminRun, solve_maxmin

__all__ = ["Clearance", "MaxMin", "ViolationAvoidance", "bisection", "resume_bisection", "resume_if_beaten",
           "confirm_bisection", "GridEpigraph", "grid_epigraph",
           "epigraph", "initial_clearance", "clearance_report", "hard_violation", "MaxminPlan", "MaxminRun",
           "solve_maxmin", "PREFIX", "METHODS"]
