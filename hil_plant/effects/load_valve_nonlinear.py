"""``load_valve_nonlinear``: the loading valve's flow law other than the paper's linear one (Dasgupta
2006 sec. 5.2), in three forms the diagnosis fits apart (held-out data picks one):

    cracking:  Q = softplus(dp - p_c) / Rpl            p_c = LV_CRACK (``relief.loading_valve_flow``)
    poppet:    Q = dp / Rpl * f(dp / p_f)              p_f = LV_FULL_OPEN, m = LV_SHARPNESS
                                                       (``poppet_opening``)
    orifice:   Q = (1 - a) Q_rig + a p_m h_n(dp / p_m) / Rpl
                                                       a = LV_ORIFICE, p_m = LV_ORIFICE_MATCH,
                                                       n = LV_ORIFICE_EXPONENT
                                                       (``orifice_law_flow``, ``throttle_flow``)

The poppet lifts in proportion to the pressure on its seat until it reaches its stop at p_f (m: how
sharp the stop), so Q ~ dp^2 / (Rpl p_f) near shut and linear through the origin when fully open.
The orifice form is a needle or throttle valve whose flow follows the square-root law: the load
setting Rpl sets its opening, and at dp = p_m it passes what the linear law passes; g is the
regularised square root with the rig's laminar region (DP_LAM). h_n(r) = sign(r) |r|^n is the
throttle's flow law (``hil_plant.models.flow_law``, regularised below DP_LAM): n = 1/2 the
square-root law of a sharp edge (then p_m h_n(dp / p_m) = sqrt(p_m) g(dp), exactly that code), up
towards 1 for a throttle whose narrow land passes its oil partly laminar. Null: p_c = 0, p_f = 0,
a = 0 (the rig's own law, linear or with its configured cracking pressure); n = 1/2.

How a real loading valve differs from the rig's linear law, and what covers it:

- *Its law* (how the flow scales with the drop): linear (the paper's), a square root (a throttle),
  or a power between them; covered by the orifice form's share a and its exponent n in 0.5..1 (a
  shape, fitted up to 0.85: at n = 1 the throttle is the linear law and its share means nothing).
- *A threshold*: a relief-type valve that passes nothing below its cracking pressure (p_c), or a
  poppet whose lift grows with the pressure until its stop (p_f, with the stop's sharpness m).
- *Where it acts*: across the loading pump (its plenum to the boost line), the only place the rig
  has one; a leak past the pump is the leakage of that pump, left out (the rig's pump is ideal:
  its displacement, Dp, is the nominal re-fit's).
- *Symmetry*: the loading pump turns one way in the logs, so the forms are odd in the drop and the
  reverse branch is never seen; an asymmetric valve is left out.
- *Dynamics of its own*: a poppet's mass and spring ring at hundreds of hertz, above what the
  pump's plenum (its volume and Kpp) passes to the logged pressures: left out (static forms).
- *What it depends on*: the drop and the load setting Rpl (the command of the load, an input);
  a setting that maps to the opening other than as 1 / Rpl shows as the match pressure p_m over
  the one or two settings a log holds; temperature is left out (the linear law's viscous part is
  covered by the rig's Rpl).
"""

from __future__ import annotations

import math

from numba import njit

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import Attachment, Span, param
from hil_plant.models.flow_law import power_law_flow
from hil_plant.models.orifice import regularised_sqrt
from hil_plant.models.relief import loading_valve_flow

__all__ = ["EFFECT", "attach", "orifice_law_flow", "poppet_opening", "throttle_flow"]

EFFECT = Effect(
    id="load_valve_nonlinear",
    description="loading valve's flow law: cracking pressure, progressive poppet or orifice",
    roles=(
        "LV_CRACK",
        "LV_FULL_OPEN",
        "LV_SHARPNESS",
        "LV_ORIFICE",
        "LV_ORIFICE_MATCH",
        "LV_ORIFICE_EXPONENT",
        "DP_LAM",
    ),
)


@njit(cache=True)
def poppet_opening(dp_Pa: float, full_open_Pa: float, stop_sharpness: float) -> float:
    """Opening fraction of a loading valve's poppet, 0..1.

    The poppet's lift follows the pressure on its seat against its spring, x = dp / p_full, up to
    its stroke stop at dp = p_full: f = x / (1 + x^m)^(1/m), m the stop's sharpness (m -> infinity:
    min(x, 1)). Near a shut valve the flow is then dp^2 / (R p_full), not dp / R.
    """
    if full_open_Pa <= 0.0:
        return 1.0
    x = abs(dp_Pa) / full_open_Pa
    if x > 1.0e6:
        return 1.0
    return x / (1.0 + x**stop_sharpness) ** (1.0 / stop_sharpness)


@njit(cache=True)
def orifice_law_flow(dp_Pa: float, resistance_Nsm5: float, match_Pa: float, dp_lam_Pa: float) -> float:
    """Flow of a loading valve that follows the orifice law, m^3/s.

    Q = sqrt(p_m) g(dp) / Rpl: the throttle the load setting Rpl opens passes what the linear law
    dp / Rpl passes at dp = p_m, so doubling dp multiplies Q by sqrt 2 (g the regularised square
    root, laminar below dp_lam, ``hil_plant.models.orifice``).
    """
    return math.sqrt(match_Pa) * regularised_sqrt(dp_Pa, dp_lam_Pa) / resistance_Nsm5


@njit(cache=True)
def throttle_flow(
    dp_Pa: float, resistance_Nsm5: float, match_Pa: float, exponent: float, dp_lam_Pa: float
) -> float:
    """Flow of a loading valve whose throttle follows Q ~ dp^n, m^3/s: p_m h_n(dp / p_m) / Rpl,
    what the linear law passes at dp = p_m (``hil_plant.models.flow_law``); at n = 1/2 it is
    ``orifice_law_flow``, exactly."""
    if exponent == 0.5:
        return orifice_law_flow(dp_Pa, resistance_Nsm5, match_Pa, dp_lam_Pa)
    return power_law_flow(1.0 / resistance_Nsm5, dp_Pa, match_Pa, exponent, dp_lam_Pa)


LV_CRACK = 0  # bound by hil_plant.models.compose
LV_FULL_OPEN = 0
LV_SHARPNESS = 0
LV_ORIFICE = 0
LV_ORIFICE_MATCH = 0
LV_ORIFICE_EXPONENT = 0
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
        q_orifice = throttle_flow(
            dp_Pa, resistance_Nsm5, p[LV_ORIFICE_MATCH], p[LV_ORIFICE_EXPONENT], p[DP_LAM]
        )
        q_load += p[LV_ORIFICE] * (q_orifice - q_load)
    return q_load


def attach(
    *,
    crack: Span,
    full_open: Span,
    sharpness: Span,
    orifice: Span,
    orifice_match: Span,
    orifice_exponent: Span,
) -> Attachment:
    """The loading valve's three flow laws at a rig's site load_flow (whose DP_LAM the rig binds),
    fitted apart: the cracking pressure p_c, the poppet's full-open pressure p_f with its stop's
    sharpness m (a shape), and the orifice law's share a with its match pressure p_m and its flow
    exponent n (shapes of that form alone)."""
    orifice_share = param(role="LV_ORIFICE", name="gap_load_orifice_fraction", unit="1", span=orifice)
    return EFFECT.attachment(
        forms={"load_flow": load_flow},
        params=(
            param(role="LV_CRACK", name="gap_load_crack_Pa", unit="Pa", span=crack),
            param(role="LV_FULL_OPEN", name="gap_load_full_open_Pa", unit="Pa", span=full_open),
            param(
                role="LV_SHARPNESS", name="gap_load_stop_sharpness", unit="1", span=sharpness, magnitude=False
            ),
            orifice_share,
            param(
                role="LV_ORIFICE_MATCH",
                name="gap_load_orifice_match_Pa",
                unit="Pa",
                span=orifice_match,
                magnitude=False,
            ),
            param(
                role="LV_ORIFICE_EXPONENT",
                name="gap_load_orifice_exponent",
                unit="1",
                span=orifice_exponent,
                magnitude=False,
                only_with=orifice_share.name,
            ),
        ),
        alternatives=True,
    )
