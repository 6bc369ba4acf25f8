"""``supply_pressure_droop``: a pressure-compensated supply that sags with the flow drawn.

    p_S,eff = p_S - k_d q_S,   q_S = K x g(p_S,eff - p_port)      solved for q_S (``effects.
                                                                  drooped_supply_pressure``)

k_d = SUPPLY_DROOP (Pa s/m^3); K x the valve's conductance at its opening, p_port the port the supply
feeds. Null: k_d = 0. A pump-limited supply instead (a constant-flow pump into a relieved volume)::

    q_pump,eff = r q_pump                  r = PUMP_FLOW_RATIO; null r = 1
"""

from __future__ import annotations

from hil_plant.models.base import FloatArray
from hil_plant.models.effects import drooped_supply_pressure

SUPPLY_DROOP = 0  # bound by hil_plant.models.compose


def supply_pressure(
    p_supply_Pa: float, conductance: float, p_fed_Pa: float, dp_lam_Pa: float, p: FloatArray
) -> float:
    """Form at site supply_pressure."""
    if p[SUPPLY_DROOP] > 0.0:
        return drooped_supply_pressure(conductance, p_supply_Pa, p_fed_Pa, p[SUPPLY_DROOP], dp_lam_Pa)
    return p_supply_Pa


PUMP_FLOW_RATIO = 0  # bound by hil_plant.models.compose


def pump_flow(q_m3_s: float, p: FloatArray) -> float:
    """Form at site pump_flow (a pump-limited supply: a worn pump delivers less, so the supply
    sags once the valve draws more than it gives): q_eff = r q, r = PUMP_FLOW_RATIO."""
    return q_m3_s * p[PUMP_FLOW_RATIO]
