"""Differential cylinder: chamber compliance with moving volumes, and end stops (Hancu 2005 eqs. 5-6).

Equations (symbols, SI units)::

    chamber volumes:  V1 = V01 + A1 y,   V2 = V02 + A2 (s - y)
    pressures:        p1' = eps_eff(p1) / V1 * (QC1 - A1 y' - K1 (p1 - p2))
                      p2' = eps_eff(p2) / V2 * (-QC2 + A2 y' + K1 (p1 - p2))
    end stops:        F_stop = k_s pen_0 - k_s pen_s - d_s y' (c_0 + c_s)

    y      piston position, 0 (retracted) .. s (extended), m;  A1, A2 bore / annulus areas, m^2
    V01/2  line and dead volumes, m^3;  eps bulk modulus, Pa;  K1 cross-piston leakage, m^3/(s Pa)
    QC1    flow into the bore side, QC2 flow out of the rod side, m^3/s
    pen_0  = softplus(-y), pen_s = softplus(y - s): penetration into a stop, m
    c_0/s  = pen / (pen + w): contact factor, so the stop damps only while touched

The stops are stiff spring-dampers (1e7 N/m, 2e4 N s/m by default): a rigid stop would make the state
jump, which no fixed-step solver can hold without chatter. The implicit step of ``hil_plant.solver``
keeps them stable at every load mass of the envelope.
"""

from __future__ import annotations

from numba import njit

from hil_plant.models.fluid import softplus


@njit(cache=False)
def chamber_volumes(
    position_m: float, v01_m3: float, v02_m3: float, a1_m2: float, a2_m2: float, stroke_m: float
) -> tuple[float, float]:
    """(bore side, rod side) oil volumes, m^3."""
    return v01_m3 + a1_m2 * position_m, v02_m3 + a2_m2 * (stroke_m - position_m)


@njit(cache=False)
def end_stop_force(
    position_m: float,
    velocity_m_s: float,
    stroke_m: float,
    stiffness_N_m: float,
    damping_Ns_m: float,
    width_m: float,
) -> float:
    """Force of the two end stops on the piston, N (positive pushes towards extension)."""
    pen_low = softplus(-position_m, width_m)
    pen_high = softplus(position_m - stroke_m, width_m)
    contact = pen_low / (pen_low + width_m) + pen_high / (pen_high + width_m)
    return stiffness_N_m * (pen_low - pen_high) - damping_Ns_m * velocity_m_s * contact
