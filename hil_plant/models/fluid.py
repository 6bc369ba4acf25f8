"""Fluid compliance with a cavitation limit.

Equations (symbols, SI units)::

    dp/dt = K * c(p, q) * q                        [Pa/s]
    c(p, q) = c_p(p) + (1 - c_p(p)) * (1 + z / sqrt(1 + z^2)) / 2,   z = q / q_ref
    c_p(p)  = (s^2 + (eps p_cav)^2) / (s^2 + p_cav^2),   s = softplus(p) over width p_cav/4

    K      bulk stiffness of the volume, N/m^5 (= bulk modulus / volume); Dasgupta (2006) Kpm, Kpp,
           after eq. 3.8: Kstf = beta/V
    q      net flow into the volume, m^3/s;  q_ref = 1e-6 m^3/s (0.06 l/min), the flow scale of the
           switch
    p      gauge pressure, Pa;  p_cav the pressure scale where dissolved air comes out of solution

Neither paper models cavitation; above a few bar c = 1 to within (p_cav/p)^2, so the papers' equations
are unchanged there. When a volume is being emptied (q < 0) below p_cav, its pressure stops falling,
as it does when the oil cavitates, so a closing valve or a motor coasting against a closed port cannot
drive a chamber to large negative gauge pressure. When flow comes back (q > 0) the full stiffness
returns at once: the model keeps no memory of a vapour volume, so a chamber that cavitated
re-pressurises as soon as it is fed (the usual lumped treatment; a vapour-volume state would be the
refinement). eps = 1e-3 keeps the stiffness positive so the state stays well posed.
"""

from __future__ import annotations

import math

from numba import njit

CAVITATION_FLOOR_RATIO = 1.0e-3
CAVITATION_FLOW_SCALE_M3_S = 1.0e-6


@njit(cache=False)
def softplus(value: float, width: float) -> float:
    """Smooth max(value, 0) with a transition of the given width (same unit as value)."""
    scaled = value / width
    if scaled > 30.0:
        return value
    if scaled < -30.0:
        return width * math.exp(scaled)
    return width * math.log1p(math.exp(scaled))


@njit(cache=False)
def compliance_factor(p_Pa: float, p_cav_Pa: float, q_net_m3_s: float) -> float:
    """Fraction of the nominal bulk stiffness acting on net inflow q at gauge pressure p."""
    s = softplus(p_Pa, 0.25 * p_cav_Pa)
    floor = CAVITATION_FLOOR_RATIO * p_cav_Pa
    by_pressure = (s * s + floor * floor) / (s * s + p_cav_Pa * p_cav_Pa)
    # an algebraic sigmoid: smooth like tanh, and cheaper in the solver's innermost loop
    z = q_net_m3_s / CAVITATION_FLOW_SCALE_M3_S
    filling = 0.5 * (1.0 + z / math.sqrt(1.0 + z * z))
    return by_pressure + (1.0 - by_pressure) * filling


@njit(cache=False)
def pressure_rate(stiffness_N_m5: float, p_Pa: float, p_cav_Pa: float, q_net_m3_s: float) -> float:
    """dp/dt of a compliant volume, Pa/s, for net inflow q (module docstring)."""
    return stiffness_N_m5 * compliance_factor(p_Pa, p_cav_Pa, q_net_m3_s) * q_net_m3_s
