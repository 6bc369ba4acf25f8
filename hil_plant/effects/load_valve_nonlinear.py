"""``load_valve_nonlinear``: the loading valve's orifice characteristic at low flow (Dasgupta 2006
sec. 5.2), in two forms the diagnosis fits apart (held-out data picks one):

    cracking:  Q = softplus(dp - p_c) / Rpl            p_c = LV_CRACK (``relief.loading_valve_flow``)
    poppet:    Q = dp / Rpl * f(dp / p_f)              p_f = LV_FULL_OPEN, m = LV_SHARPNESS
                                                       (``effects.poppet_opening``)

Null: p_c = 0 and p_f = 0 (the rig's own law, linear or with its configured cracking pressure).
"""

from __future__ import annotations

from hil_plant.models.base import FloatArray
from hil_plant.models.effects import poppet_opening
from hil_plant.models.relief import loading_valve_flow

LV_CRACK = 0  # bound by hil_plant.models.compose
LV_FULL_OPEN = 0
LV_SHARPNESS = 0


def load_flow(dp_Pa: float, resistance_Nsm5: float, nonlinear: bool, crack_Pa: float, p: FloatArray) -> float:
    """Form at site load_flow."""
    if p[LV_CRACK] > 0.0:
        crack_Pa = p[LV_CRACK]
        nonlinear = True
    q_load = loading_valve_flow(dp_Pa, resistance_Nsm5, nonlinear, crack_Pa)
    if p[LV_FULL_OPEN] > 0.0:
        q_load *= poppet_opening(dp_Pa, p[LV_FULL_OPEN], p[LV_SHARPNESS])
    return q_load
