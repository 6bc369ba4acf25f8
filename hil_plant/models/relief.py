"""Relief and loading valves.

Loading valve of the hst plant (Dasgupta 2006 eq. 5.2, linear, the default)::

    Vpl = (Ppp - Pbp) / Rpl

Non-linear loading-valve characteristic (off by default; the paper's sec. 5.2 names it as a cause of
the low-speed deviations): a relief poppet that stays shut below its cracking pressure and is linear
above it, so at low flow the pump pressure sits near the cracking pressure rather than falling to the
boost pressure::

    Vpl = softplus(Ppp - Pbp - p_crack) / Rpl

Pressure relief valve of the cylinder plant's constant-flow pump (Hancu 2005: QS = 3.8 l/min,
pmax <= 60 bar)::

    Q_relief = softplus(p_S - p_crack) * QS / dp_override

    p_crack     cracking pressure, Pa; dp_override the pressure rise above cracking at which the whole
                pump flow QS passes the valve (the valve's pressure override), Pa
"""

from __future__ import annotations

from numba import njit

from hil_plant.models.fluid import softplus


@njit(cache=False)
def loading_valve_flow(
    dp_Pa: float, load_resistance_Nsm5: float, nonlinear: bool, p_crack_Pa: float
) -> float:
    """Flow through the hst loading valve, m^3/s, for a pressure drop dp = Ppp - Pbp."""
    if nonlinear:
        return softplus(dp_Pa - p_crack_Pa, 0.05 * p_crack_Pa + 1.0e3) / load_resistance_Nsm5
    return dp_Pa / load_resistance_Nsm5


@njit(cache=False)
def relief_flow(p_Pa: float, p_crack_Pa: float, override_Pa: float, rated_flow_m3_s: float) -> float:
    """Flow through a direct relief valve, m^3/s; rated_flow passes at p_crack + override."""
    return softplus(p_Pa - p_crack_Pa, 0.1 * override_Pa) * rated_flow_m3_s / override_Pa
