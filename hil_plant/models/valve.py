"""Servo-valves: spool dynamics, dead band, and the critically lapped four-way bridge.

Spool dynamics (symbols, units)::

    second order (Dasgupta 2006 eq. 3.3):
        x'' + 2 zeta wn x' + wn^2 x = wn^2 ksv i
    first order (Hancu 2005 eq. 8, DDV633 with integrated spool position loop):
        tau x' + x = K_S U

    x     spool position. For the hst plant it is carried as its current equivalent in mA (x/ksv),
          because the paper's flow constant kf = 1.04e-8 is in m^3/s per (mA sqrt(Pa)); the spool
          travel in mm is ksv * x. For the cylinder plant it is the fraction of full opening, -1..1.
    wn    natural frequency, rad/s;  zeta  damping ratio;  tau  time constant, s

Dead band (Dasgupta 2006 sec. 5.3.5, vdb; off by default)::

    x_eff = sign(x) * max(|x| - x_db, 0)       the ports stay shut until the spool passes the lap

Opening law (a metering edge whose port area is not linear in the spool's travel: a notched,
progressive spool, gamma > 1, or a degressive one, gamma < 1; off by default, gamma = 1)::

    x_eff = sign(x) x_full (|x| / x_full)^gamma           linear below |x| = 0.02 x_full

Four-way critically lapped bridge (Dasgupta 2006 eqs. 3.1-3.2 and the crossed paths for x < 0;
Hancu 2005 eqs. 10-11)::

    x_eff >= 0:  q_A =  K x_eff g(p_S - p_A)      q_B = K x_eff g(p_B - p_T)
    x_eff <  0:  q_A = -K |x_eff| g(p_A - p_T)    q_B = -K |x_eff| g(p_S - p_B)

    q_A   flow from the valve into port A (motor inlet / cylinder bore side), m^3/s
    q_B   flow from port B back into the valve (motor outlet / cylinder rod side), m^3/s
    K     flow coefficient per unit of x, m^3/s per (unit of x * sqrt(Pa))
    g     the regularised square root of ``hil_plant.models.orifice``
"""

from __future__ import annotations

from numba import njit

from hil_plant.models.orifice import regularised_sqrt


@njit(cache=False)
def lap(x: float, width_positive: float, width_negative: float) -> float:
    """Spool opening left after a lap of ``width_positive`` on the positive side of null and
    ``width_negative`` on the negative one (unit of x): an asymmetrically ground spool."""
    if x > width_positive:
        return x - width_positive
    if x < -width_negative:
        return x + width_negative
    return 0.0


@njit(cache=False)
def dead_band(x: float, width: float) -> float:
    """Spool opening left after a symmetric dead band of the given half-width (unit of x)."""
    return lap(x, width, width)


#: below this fraction of the full opening the opening law is continued linearly: a power below 1
#: has an infinite gain at null, which no real edge has (its radial clearance) and no solver steps
OPENING_LAW_LINEAR_BELOW = 0.02


@njit(cache=False)
def opening_law(x: float, full: float, exponent: float) -> float:
    """Spool opening through the power law x_full (|x| / x_full)^gamma (module docstring)."""
    if full <= 0.0 or exponent == 1.0:
        return x
    ratio = abs(x) / full
    if ratio < OPENING_LAW_LINEAR_BELOW:
        shaped = ratio * OPENING_LAW_LINEAR_BELOW ** (exponent - 1.0)
    else:
        shaped = ratio**exponent
    return full * shaped if x >= 0.0 else -full * shaped


@njit(cache=False)
def clip(value: float, low: float, high: float) -> float:
    """Limit value to [low, high]."""
    if value < low:
        return low
    if value > high:
        return high
    return value


@njit(cache=False)
def four_way_flows(
    opening: float,
    coefficient: float,
    p_supply_Pa: float,
    p_tank_Pa: float,
    p_a_Pa: float,
    p_b_Pa: float,
    dp_lam_Pa: float,
) -> tuple[float, float]:
    """(q_A, q_B) in m^3/s of a critically lapped symmetric four-way valve (module docstring)."""
    if opening >= 0.0:
        gain = coefficient * opening
        q_a = gain * regularised_sqrt(p_supply_Pa - p_a_Pa, dp_lam_Pa)
        q_b = gain * regularised_sqrt(p_b_Pa - p_tank_Pa, dp_lam_Pa)
    else:
        gain = -coefficient * opening
        q_a = -gain * regularised_sqrt(p_a_Pa - p_tank_Pa, dp_lam_Pa)
        q_b = -gain * regularised_sqrt(p_supply_Pa - p_b_Pa, dp_lam_Pa)
    return q_a, q_b


@njit(cache=False)
def supply_flow(
    opening: float,
    coefficient: float,
    p_supply_Pa: float,
    p_a_Pa: float,
    p_b_Pa: float,
    dp_lam_Pa: float,
) -> float:
    """Flow drawn from the supply port, m^3/s (the P->A path for x >= 0, P->B for x < 0)."""
    if opening >= 0.0:
        return coefficient * opening * regularised_sqrt(p_supply_Pa - p_a_Pa, dp_lam_Pa)
    return -coefficient * opening * regularised_sqrt(p_supply_Pa - p_b_Pa, dp_lam_Pa)
