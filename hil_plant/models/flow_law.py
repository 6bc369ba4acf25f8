"""A flow law between laminar and turbulent: a leak path, a throttle or a line whose flow grows as a
power of its pressure drop, matched to a conductance at a reference drop.

Equations (symbols, SI units)::

    Q = G p_ref h(dp / p_ref)                          [m^3/s]
    h(r) = sign(r) |r|^a                               for |r| >= r_lam
    h(r) = r_lam^a (A s + B s^3),  s = r / r_lam       for |r| < r_lam
    A = (3 - a) / 2,  B = (a - 1) / 2,  r_lam = dp_lam / p_ref

    G       the path's conductance at the reference drop, m^3/(s Pa): Q(p_ref) = G p_ref
    p_ref   reference drop, Pa, where the law passes what the laminar law G dp passes
    a       flow exponent: 1 laminar (a long narrow gap, Hagen-Poiseuille), 0.5 turbulent (a
            sharp-edged orifice), between them a short gap or a worn edge
    dp_lam  transition drop below which the odd cubic replaces the power, Pa

The power law has an infinite slope at dp = 0 for a < 1, which a fixed-step implicit solver cannot
linearise; the odd cubic below dp_lam matches its value and slope at +-dp_lam (C1), so the slope at
zero is finite, A r_lam^(a-1) G. At a = 1 it is G dp exactly; at a = 0.5 it is the regularised square
root of ``hil_plant.models.orifice`` scaled by sqrt(p_ref).
"""

from __future__ import annotations

from numba import njit

__all__ = ["power_law_flow", "regularised_power"]


@njit(cache=False)
def regularised_power(ratio: float, ratio_lam: float, exponent: float) -> float:
    """sign(r) |r|^a, replaced by a C1 odd cubic for |r| < r_lam (module docstring)."""
    if ratio >= ratio_lam:
        return ratio**exponent
    if ratio <= -ratio_lam:
        return -((-ratio) ** exponent)
    s = ratio / ratio_lam
    return ratio_lam**exponent * s * (0.5 * (3.0 - exponent) + 0.5 * (exponent - 1.0) * s * s)


@njit(cache=False)
def power_law_flow(
    conductance_m3_s_Pa: float, dp_Pa: float, p_ref_Pa: float, exponent: float, dp_lam_Pa: float
) -> float:
    """Q = G p_ref h(dp / p_ref), m^3/s (module docstring); a = 1 gives G dp exactly."""
    if exponent == 1.0:
        return conductance_m3_s_Pa * dp_Pa
    ratio_lam = max(dp_lam_Pa, 1.0e-9 * p_ref_Pa) / p_ref_Pa
    return conductance_m3_s_Pa * p_ref_Pa * regularised_power(dp_Pa / p_ref_Pa, ratio_lam, exponent)
