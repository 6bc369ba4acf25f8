"""Turbulent orifice with a laminar region near zero pressure drop.

Equations (symbols, SI units)::

    Q = K * g(dp)                                  [m^3/s]
    g(dp) = sign(dp) * sqrt(|dp|)                  for |dp| >= dp_lam
    g(dp) = (dp / sqrt(dp_lam)) * (5/4 - dp^2 / (4 dp_lam^2))   for |dp| < dp_lam

    K       flow coefficient, m^3/s per sqrt(Pa) (Cd * A * sqrt(2/rho) for a sharp-edged orifice)
    dp      pressure drop across the orifice, Pa
    dp_lam  transition pressure drop, Pa

The square-root law of Dasgupta (2006) eqs. 3.1-3.2 and Hancu (2005) eqs. 10-11 has an infinite slope
at dp = 0, which a fixed-step implicit solver cannot linearise. The odd cubic below dp_lam matches the
square root's value and slope at +-dp_lam (C1), so the flow is continuous, differentiable and its slope
at zero is finite, 5/(4 sqrt(dp_lam)): the laminar region that Simscape and Modelica orifices use.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=False)
def regularised_sqrt(dp_Pa: float, dp_lam_Pa: float) -> float:
    """sign(dp)*sqrt(|dp|), replaced by a C1 odd cubic for |dp| < dp_lam (see module docstring)."""
    if dp_Pa >= dp_lam_Pa:
        return math.sqrt(dp_Pa)
    if dp_Pa <= -dp_lam_Pa:
        return -math.sqrt(-dp_Pa)
    ratio = dp_Pa / dp_lam_Pa
    return dp_Pa / math.sqrt(dp_lam_Pa) * (1.25 - 0.25 * ratio * ratio)


@njit(cache=False)
def orifice_flow(coefficient: float, dp_Pa: float, dp_lam_Pa: float) -> float:
    """Flow through an orifice of the given coefficient (m^3/s per sqrt(Pa)), in m^3/s."""
    return coefficient * regularised_sqrt(dp_Pa, dp_lam_Pa)
