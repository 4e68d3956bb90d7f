"""Oscillators and stiff scalar problems: van der Pol (two statements), Rayleigh, hypersensitive.

The uncontrolled van der Pol and Rayleigh oscillators have an unstable
equilibrium at the origin (linearization λ² − λ + 1 = 0, resp. λ² − 1.4λ + 1 = 0:
Re λ > 0), hence the feature "unstable".
"""

from __future__ import annotations

from ..problem import PathConstraint, Problem
from .base import ZooProblem


def van_der_pol() -> Problem:
    """Balsa-Canto et al. (2002) Case 6.1 / PROPT "Van der Pol Oscillator".

        min ∫_0^5 x1² + x2² + u² dt
        x1' = (1 − x2²) x1 − x2 + u,  x2' = x1,  x(0) = (0, 1),  −0.3 ≤ u ≤ 1
    """
    return Problem(
        states=["x1", "x2"], controls=["u"],
        dynamics=lambda t, x, u, p: [(1 - x[1] ** 2) * x[0] - x[1] + u[0], x[0]],
        x0=[0.0, 1.0], T=5.0, control_bounds=(-0.3, 1.0),
        running_cost=lambda t, x, u, p: x[0] ** 2 + x[1] ** 2 + u[0] ** 2,
        name="van-der-pol",
    )


def van_der_pol_state(y2_min: float = -0.4) -> Problem:
    """Betts (2010) test problem 10.144 (Example 4.11): van der Pol with the state bound y2 ≥ −0.4.

        min ∫_0^5 u² + y1² + y2² dt
        y1' = y2,  y2' = (1 − y1²) y2 − y1 + u,  y(0) = (1, 0),  y2(t) ≥ −0.4

    Parameters
    ----------
    y2_min : float
        Lower bound on y2 (Betts: −0.4).
    """
    return Problem(
        states=["y1", "y2"], controls=["u"],
        dynamics=lambda t, x, u, p: [x[1], (1 - x[0] ** 2) * x[1] - x[0] + u[0]],
        x0=[1.0, 0.0], T=5.0, control_bounds=(-10.0, 10.0),
        running_cost=lambda t, x, u, p: u[0] ** 2 + x[0] ** 2 + x[1] ** 2,
        path=[PathConstraint("y2_min", lambda t, x, u, p: y2_min - x[1])],
        name="van-der-pol-state",
    )


def rayleigh_mixed() -> Problem:
    """Betts (2010) test problem 10.113 (Example 4.10): Rayleigh with the mixed constraint u + x1/6 ≤ 0.

        min ∫_0^4.5 u² + x1² dt
        x1' = x2,  x2' = −x1 + x2 (1.4 − 0.14 x2²) + 4u,  x(0) = (−5, −5)
    """
    return Problem(
        states=["x1", "x2"], controls=["u"],
        dynamics=lambda t, x, u, p: [x[1], -x[0] + x[1] * (1.4 - 0.14 * x[1] ** 2) + 4 * u[0]],
        x0=[-5.0, -5.0], T=4.5, control_bounds=(-10.0, 10.0),
        running_cost=lambda t, x, u, p: u[0] ** 2 + x[0] ** 2,
        path=[PathConstraint("mixed", lambda t, x, u, p: u[0] + x[0] / 6)],
        name="rayleigh-mixed",
    )


def hypersensitive(tf: float = 50.0) -> Problem:
    """Rao & Mease (2000) hypersensitive problem as PSOPT states it (tf = 50).

        min ∫_0^tf (x² + u²)/2 dt,  x' = −x³ + u,  x(0) = 1.5,  x(tf) = 1,  |u| ≤ 50

    Parameters
    ----------
    tf : float
        Fixed horizon (PSOPT: 50).
    """
    return Problem(
        states=["x"], controls=["u"],
        dynamics=lambda t, x, u, p: [-x[0] ** 3 + u[0]],
        x0=[1.5], T=tf, control_bounds=(-50.0, 50.0),
        running_cost=lambda t, x, u, p: 0.5 * (x[0] ** 2 + u[0] ** 2),
        terminal={"x": 1.0},
        name="hypersensitive",
    )


PROBLEMS = (
    ZooProblem(
        name="van-der-pol", summary="van der Pol, min ∫x1² + x2² + u², −0.3 ≤ u ≤ 1, T = 5",
        factory=van_der_pol, P=20, published=2.867259538,
        source="TOMLAB PROPT User's Guide, example 'Van der Pol Oscillator' (Balsa-Canto, Banga, Alonso & "
               "Vassiliadis 2002, Case Study 6.1): f_k = 2.867259538 (SNOPT, 60 collocation points)",
        features=("fixed-T", "unstable"),
        notes="the PROPT value is itself a 60-point collocation result (polynomial control).",
    ),
    ZooProblem(
        name="van-der-pol-state", summary="van der Pol with the state constraint y2 ≥ −0.4, T = 5",
        factory=van_der_pol_state, P=20, published=2.95369916,
        source="J. T. Betts, Practical Methods for Optimal Control Using Nonlinear Programming, 3rd ed., "
               "test problem 10.144 (section 4.14, Example 4.11), J* = 2.95369916 as quoted in "
               "csu-hmc/opty examples-gallery/plot_betts_10_144_145.py (commit 75e8afa)",
        features=("fixed-T", "state-path", "unstable"),
        notes="the source has no control bound: |u| ≤ 10 added for a finite box, inactive (max |u| ≈ 1.3); "
              "cost without a factor ½ (checked: the P = 50 reference is 2.9566).",
    ),
    ZooProblem(
        name="rayleigh-mixed", summary="Rayleigh oscillator, min ∫u² + x1², mixed constraint u + x1/6 ≤ 0",
        factory=rayleigh_mixed, P=20, published=44.8044433,
        source="J. T. Betts, Practical Methods ..., 3rd ed., test problem 10.113 (section 4.14, Example 4.10), "
               "J* = 44.8044433 as quoted in csu-hmc/opty examples-gallery/plot_betts_10_113.py (commit 3f82a52) "
               "and as 'sosSolution' in NASA GMAT's CSALT Rayleigh control-path-constraint test; "
               "statement also in PSOPT/psopt examples/rayleigh/rayleigh.cxx",
        features=("fixed-T", "mixed-path", "unstable"),
        notes="|u| ≤ 10 as in PSOPT's rayleigh.cxx (Betts: none), inactive. cpet's thesis example 'rayleigh' "
              "is the same problem.",
    ),
    ZooProblem(
        name="hypersensitive", summary="Rao–Mease hypersensitive x' = −x³ + u, tf = 50, two boundary layers",
        factory=hypersensitive, P=50, published=1.330826,
        source="PSOPT/psopt examples/hypersensitive/hypersensitive.cxx ('Reference: Rao and Mease (2000)'; "
               "tf = 50, |u| ≤ 50); J = 1.330826 in PSOPT doc/SQP_ALL_EXAMPLES.csv (IPOPT and SQP agree)",
        features=("fixed-T", "terminal-equality", "stiff"),
        notes="equal intervals of length 1 cannot resolve the boundary layers: the P = 50 equal-interval "
              "optimum is 18 % above J*; the same collocation at P = 200 / 800 (n_sub 4) gives 1.3499 / 1.3321, approaching J*.  "
              "The time-scaled NLP is badly conditioned (intervals from 0.023 long in the boundary layers to 3.5 "
              "in between): SLSQP's starts stop at the iteration limit, verified feasible (1.33210), and the "
              "start pipeline's polish start (IPOPT, exact Hessian) converges from there.",
    ),
)
