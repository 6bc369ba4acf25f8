"""``load_valve_nonlinear``: the loading valve's flow law other than the paper's linear one (Dasgupta
2006 sec. 5.2), in three forms the diagnosis fits apart (held-out data picks one):

    cracking:  Q = softplus(dp - p_c) / Rpl            p_c = LV_CRACK (``relief.loading_valve_flow``)
    poppet:    Q = dp / Rpl * f(dp / p_f)              p_f = LV_FULL_OPEN, m = LV_SHARPNESS
                                                       (``effects.poppet_opening``)
    orifice:   Q = (1 - a) Q_rig + a sqrt(p_m) g(dp) / Rpl
                                                       a = LV_ORIFICE, p_m = LV_ORIFICE_MATCH
                                                       (``effects.orifice_law_flow``)

The orifice form is a needle or throttle valve whose flow follows the square-root law: the load
setting Rpl sets its opening, and at dp = p_m it passes what the linear law passes; g is the
regularised square root with the rig's laminar region (DP_LAM). Null: p_c = 0, p_f = 0, a = 0 (the
rig's own law, linear or with its configured cracking pressure).
"""

from __future__ import annotations

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.effects import orifice_law_flow, poppet_opening
from hil_plant.models.relief import loading_valve_flow

LV_CRACK = 0  # bound by hil_plant.models.compose
LV_FULL_OPEN = 0
LV_SHARPNESS = 0
LV_ORIFICE = 0
LV_ORIFICE_MATCH = 0
DP_LAM = 0


def load_flow(dp_Pa: float, resistance_Nsm5: float, nonlinear: bool, crack_Pa: float, p: FloatArray) -> float:
    """Form at site load_flow."""
    if p[LV_CRACK] > 0.0:
        crack_Pa = p[LV_CRACK]
        nonlinear = True
    q_load = loading_valve_flow(dp_Pa, resistance_Nsm5, nonlinear, crack_Pa)
    if p[LV_FULL_OPEN] > 0.0:
        q_load *= poppet_opening(dp_Pa, p[LV_FULL_OPEN], p[LV_SHARPNESS])
    if p[LV_ORIFICE] > 0.0:
        q_orifice = orifice_law_flow(dp_Pa, resistance_Nsm5, p[LV_ORIFICE_MATCH], p[DP_LAM])
        q_load += p[LV_ORIFICE] * (q_orifice - q_load)
    return q_load


EFFECT = Effect(
    id="load_valve_nonlinear",
    description="loading valve's flow law: cracking pressure, progressive poppet or orifice",
    roles=(
        "LV_CRACK",
        "LV_FULL_OPEN",
        "LV_SHARPNESS",
        "LV_ORIFICE",
        "LV_ORIFICE_MATCH",
        "DP_LAM",
    ),
)
