"""``supply_pressure_droop``: a supply that sags with the flow drawn, in the families a rig shows,
fitted apart where a rig carries more than one (held-out data picks one):

    flow droop:       p_S,eff = p_S - k_d q_S,   q_S = K x g(p_S,eff - p_port)   solved for q_S
                      (a pressure-compensated pump's droop, ``drooped_supply_pressure``)
    line resistance:  p_S,eff = p_S - R_l q_S - R q_S |q_S|
                      (``laminar_line_loss_supply_pressure``; ``line_loss_supply_pressure`` at R_l = 0)
                      a long or narrow supply line, its length laminar, its fittings turbulent: in
                      series with the metering edge
    accumulator:      p_S,eff = p_S - s,   s' = k(p) (q_S - q_pump min(s / b, 1))
                      k(p) = k_S (p_abs / p_S,abs)^(1 + 1/n)       (``accumulator_sag_rate``)
                      a gas-charged volume: the pressure falls with the volume drawn (the gas law,
                      exponent n), and the pump refills it at its flow q_pump, its compensator
                      throttling over the band b as the set pressure returns; with a small gas
                      volume (large k_S) it is the pump-limited supply, a pump of limited flow
                      feeding a relieved volume

k_d = SUPPLY_DROOP (Pa s/m^3), R = SUPPLY_LINE_LOSS (Pa s^2/m^6), R_l = SUPPLY_LINE_LAMINAR (Pa s/m^3,
a shape of the line form), k_S = SUPPLY_ACCUMULATOR (Pa/m^3,
n p_S,abs over the gas volume at the set pressure), q_pump = SUPPLY_PUMP_FLOW, n =
SUPPLY_GAS_EXPONENT, b = SUPPLY_COMPENSATOR_BAND; s = SUPPLY_SAG, a state the accumulator adds; K x
the valve's conductance at its opening, p_port the port the supply feeds, q_S the flow the valve
draws (the rig's ``valve_supply_flow``). Null: k_d = 0, R = 0, k_S = 0 (the sag frozen at 0).

On a rig whose supply pressure is a state fed by its pump (the cylinder), four forms are fitted
apart: the pump-limited supply is the pump's flow scaled, or a worn pump's slip flow growing with
the pressure it delivers against; the line resistance sits between the pump's node (where ps is
read) and the valve's P port; and the accumulator is a gas volume on that node, its compliance
beside the oil's::

    q_pump,eff = r q_pump                  r = PUMP_FLOW_RATIO; null r = 1
    q_pump,eff = q_pump - C_s max(p_S, 0)  C_s = PUMP_SLIP (m^3/(s Pa)); null C_s = 0
    p_P = p_S - R_l q_S - R q_S |q_S|      R = SUPPLY_LINE_LOSS, R_l = SUPPLY_LINE_LAMINAR
                                           (``line_supply_pressure``); null R = 0
    k_eff = 1 / (1 / k + C_gas(p_S))       k = eps / V_S the node's stiffness over its volume
    C_gas = V_g (p_set,abs / p_abs)^(1/n) / (n p_abs)       (``accumulator_supply_stiffness``)

V_g = ACCUMULATOR_GAS (m^3, the gas volume at the set pressure p_set = P_SET, the relief setting),
n = SUPPLY_GAS_EXPONENT, p_abs = p_S + p_atm; null V_g = 0.

The cylinder's line carries a laminar loss R_l (Pa s/m^3) beside the turbulent one, a shape of the
line form (it acts with R > 0 only): a hose's length loses in proportion to the flow, its fittings
with its square, and a turbulent loss alone, fitted to a hose that has both, is twice too steep at
a fast move's flow and too weak at a slow one's. A line that is laminar alone is R_l with R at a
trace. The hst's line carries the same laminar part (its supply line form above).

How a real rig's supply differs from a fixed pressure, and what covers it:

- *How the sag scales with the flow drawn*: linear (a pressure-compensated pump's droop, k_d q),
  quadratic (a line's fittings, R q |q|), or between them (a hose's length, R_l q, beside its
  fittings): the droop member, and the line member with its laminar shape R_l, which together
  span a sag from linear to quadratic in the flow; a single exponent in place of the two would be
  one law where a line has both parts at once.
- *Dynamics of its own*: an accumulator (a gas volume, its polytropic exponent a constant), which
  the pump refills at its flow (the hst, a shape) or which sits on the pumped node beside the oil
  (the cylinder); a compensator's own response time is left out: it is tens of milliseconds, and
  over a log shows as the accumulator's sag or the droop.
- *The pump*: on the cylinder, whose supply pressure is a state fed by its pump, a pump that gives
  a share of its flow, or whose slip grows with the pressure (C_s p); on the hst the supply is a
  set pressure, and a pump-limited supply is the accumulator member with a small gas volume, its
  pump's flow fitted. Slip growing with pressure on the hst is left out: its supply stays within
  the compensator's band of the set pressure except while the accumulator sags, so C_s p is
  nearly a constant there, a lower pump flow, which the fitted pump flow already covers.
- *Where it acts*: between the supply and the valve's P port (the hst's Psupl, the cylinder's
  ps read at the pump's gauge); a loss in the return line (the tank port's back pressure) is left
  out: the rig's return is at tank pressure, and a back pressure shows as the supply's (the
  metering edge sees the difference of the two).
- *Symmetry*: the sag follows the flow drawn, which is one way (the supply feeds the valve).
- *What it depends on*: the flow drawn, the sag's state, the supply pressure; temperature is
  left out (the line's laminar part scales with viscosity, held over a log).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

from numba import njit

from hil_plant.effects.bulk_modulus import P_ATM_PA
from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import Attachment, EffectParam, EffectState, Span, param
from hil_plant.models.orifice import regularised_sqrt

__all__ = [
    "EFFECT",
    "accumulator_sag_rate",
    "attach",
    "attach_pumped",
    "drooped_supply_pressure",
    "gas_compliance",
    "laminar_line_loss_supply_pressure",
    "line_loss",
    "line_loss_supply_pressure",
]

EFFECT = Effect(
    id="supply_pressure_droop",
    description="supply pressure that sags with the flow drawn (droop, line, accumulator)",
    roles=(
        "SUPPLY_DROOP",
        "SUPPLY_LINE_LOSS",
        "SUPPLY_LINE_LAMINAR",
        "SUPPLY_ACCUMULATOR",
        "SUPPLY_PUMP_FLOW",
        "SUPPLY_GAS_EXPONENT",
        "SUPPLY_COMPENSATOR_BAND",
        "SUPPLY_SAG",
        "P_SUPPLY",
        "PUMP_FLOW_RATIO",
        "PUMP_SLIP",
        "ACCUMULATOR_GAS",
        "P_SET",
    ),
)


@njit(cache=True)
def drooped_supply_pressure(
    gain: float, p_nominal_Pa: float, p_port_Pa: float, droop_Pa_s_m3: float, dp_lam_Pa: float
) -> float:
    """p_S,eff = p_S - k_d q with q = gain g(p_S,eff - p_port).

    h(q) = q - gain g(p_S - k_d q - p_port) is increasing and convex in q, so Newton's method from
    the undrooped flow (where h >= 0) converges monotonically from above.
    """
    if droop_Pa_s_m3 <= 0.0 or gain <= 0.0:
        return p_nominal_Pa
    q = gain * regularised_sqrt(p_nominal_Pa - p_port_Pa, dp_lam_Pa)
    for _ in range(6):
        dp = p_nominal_Pa - droop_Pa_s_m3 * q - p_port_Pa
        if abs(dp) >= dp_lam_Pa:
            slope = 0.5 / math.sqrt(abs(dp))
        else:
            ratio = dp / dp_lam_Pa
            slope = (1.25 - 0.75 * ratio * ratio) / math.sqrt(dp_lam_Pa)
        h = q - gain * regularised_sqrt(dp, dp_lam_Pa)
        q -= h / (1.0 + gain * droop_Pa_s_m3 * slope)
    return p_nominal_Pa - droop_Pa_s_m3 * q


@njit(cache=True)
def line_loss_supply_pressure(
    gain: float, p_nominal_Pa: float, p_port_Pa: float, loss_Pa_s2_m6: float
) -> float:
    """p_S,eff = p_S - R q|q| with q = gain sqrt(p_S,eff - p_port).

    The line and the metering edge are two orifices in series: the drop shares in the ratio of
    their squared resistances, p_S - p_S,eff = (p_S - p_port) R K^2 / (1 + R K^2), in either flow
    direction (exact where the edge is turbulent; the same smooth share in its laminar region).
    """
    if loss_Pa_s2_m6 <= 0.0 or gain <= 0.0:
        return p_nominal_Pa
    share = loss_Pa_s2_m6 * gain * gain
    return p_nominal_Pa - (p_nominal_Pa - p_port_Pa) * share / (1.0 + share)


@njit(cache=True)
def laminar_line_loss_supply_pressure(
    gain: float, p_nominal_Pa: float, p_port_Pa: float, laminar_Pa_s_m3: float, loss_Pa_s2_m6: float
) -> float:
    """p_S,eff = p_S - R_l q - R q|q| with q = gain sqrt(p_S,eff - p_port):
    a line with a laminar loss (its length, Hagen-Poiseuille) beside the turbulent one (its
    fittings and bends), in series with the metering edge.

    The drop dp = p_S - p_port drives q through all three: (1/K^2 + R) q^2 + R_l q = dp, solved for
    q = 2 dp / (R_l + sqrt(R_l^2 + 4 (1/K^2 + R) dp)) (the form without cancellation), by symmetry
    for either sign of dp. Without the laminar loss it is ``line_loss_supply_pressure``, exactly.
    """
    if laminar_Pa_s_m3 <= 0.0:
        return line_loss_supply_pressure(gain, p_nominal_Pa, p_port_Pa, loss_Pa_s2_m6)
    if gain <= 0.0:
        return p_nominal_Pa
    dp = abs(p_nominal_Pa - p_port_Pa)
    turbulent = max(loss_Pa_s2_m6, 0.0)
    quadratic = 1.0 / (gain * gain) + turbulent
    q = 2.0 * dp / (laminar_Pa_s_m3 + math.sqrt(laminar_Pa_s_m3 * laminar_Pa_s_m3 + 4.0 * quadratic * dp))
    drop = laminar_Pa_s_m3 * q + turbulent * q * q
    return p_nominal_Pa - drop if p_nominal_Pa >= p_port_Pa else p_nominal_Pa + drop


@njit(cache=True)
def accumulator_sag_rate(
    sag_Pa: float,
    q_drawn_m3_s: float,
    p_set_Pa: float,
    stiffness_Pa_m3: float,
    q_pump_m3_s: float,
    gas_exponent: float,
    band_Pa: float,
) -> float:
    """ds/dt of an accumulator's sag s = p_set - p below its set pressure.

    The gas (p V^n constant) stiffens as it is compressed: dp/dV = n p / V = k_S (p / p_set)^(1+1/n)
    in absolute pressures, k_S its value at p_set. The pump refills at its flow, its compensator
    throttling it over the band as p returns to p_set (and relieving above it).
    """
    p_abs = max(p_set_Pa - sag_Pa + P_ATM_PA, 0.2e5)
    ratio = p_abs / (p_set_Pa + P_ATM_PA)
    stiffness = stiffness_Pa_m3 * ratio ** (1.0 + 1.0 / gas_exponent)
    refill = q_pump_m3_s * min(sag_Pa / band_Pa, 1.0)
    return stiffness * (q_drawn_m3_s - refill)


@njit(cache=True)
def gas_compliance(p_Pa: float, p_set_Pa: float, gas_at_set_m3: float, exponent: float) -> float:
    """-dV/dp of a gas charge (p V^n constant), m^3/Pa, at gauge pressure p: V_g at the set pressure
    (the accumulator on a supply node). The gas is held at a fifth of an
    atmosphere absolute at least, as a solver may step below it."""
    p_abs = max(p_Pa + P_ATM_PA, 0.2e5)
    return gas_at_set_m3 * ((p_set_Pa + P_ATM_PA) / p_abs) ** (1.0 / exponent) / (exponent * p_abs)


SUPPLY_DROOP = 0  # bound by hil_plant.models.compose
SUPPLY_LINE_LOSS = 0
SUPPLY_LINE_LAMINAR = 0
SUPPLY_ACCUMULATOR = 0
SUPPLY_PUMP_FLOW = 0
SUPPLY_GAS_EXPONENT = 0
SUPPLY_COMPENSATOR_BAND = 0
SUPPLY_SAG = 0
P_SUPPLY = 0
valve_supply_flow: Any = None  # the rig's helper, bound by hil_plant.models.compose


def supply_pressure(
    p_supply_Pa: float, conductance: float, p_fed_Pa: float, dp_lam_Pa: float, x: FloatArray, p: FloatArray
) -> float:
    """Form at site supply_pressure: the accumulator's sag, then the line's loss (laminar and
    turbulent), then the droop."""
    if p[SUPPLY_ACCUMULATOR] > 0.0:
        p_supply_Pa = p_supply_Pa - x[SUPPLY_SAG]
    if p[SUPPLY_LINE_LOSS] > 0.0:
        p_supply_Pa = laminar_line_loss_supply_pressure(
            conductance, p_supply_Pa, p_fed_Pa, p[SUPPLY_LINE_LAMINAR], p[SUPPLY_LINE_LOSS]
        )
    if p[SUPPLY_DROOP] > 0.0:
        return drooped_supply_pressure(conductance, p_supply_Pa, p_fed_Pa, p[SUPPLY_DROOP], dp_lam_Pa)
    return p_supply_Pa


def effect_states(x: FloatArray, u: FloatArray, p: FloatArray, dxdt: FloatArray) -> None:
    """Form at site effect_states: the accumulator's sag rate (frozen at null)."""
    if p[SUPPLY_ACCUMULATOR] > 0.0:
        dxdt[SUPPLY_SAG] = accumulator_sag_rate(
            x[SUPPLY_SAG],
            valve_supply_flow(x, p),
            p[P_SUPPLY],
            p[SUPPLY_ACCUMULATOR],
            p[SUPPLY_PUMP_FLOW],
            p[SUPPLY_GAS_EXPONENT],
            p[SUPPLY_COMPENSATOR_BAND],
        )
    else:
        dxdt[SUPPLY_SAG] = 0.0


def prepare(
    x: FloatArray,
    p: FloatArray,
    index: Mapping[str, int],
    supply_flow: Callable[[FloatArray, FloatArray], Any],
) -> None:
    """At a window's start the accumulator has settled on what the valve draws there: within the
    compensator's band while the pump gives what is drawn, else sagged until the valve draws just
    the pump's flow (the sag is slow; a start at the set pressure would take seconds to forget)."""
    sag = index["SUPPLY_SAG"]
    x[sag] = 0.0
    if p[index["SUPPLY_ACCUMULATOR"]] <= 0.0:
        return
    q_pump = p[index["SUPPLY_PUMP_FLOW"]]
    drawn = float(supply_flow(x, p))
    if drawn <= q_pump:
        x[sag] = max(drawn, 0.0) / q_pump * p[index["SUPPLY_COMPENSATOR_BAND"]]
        return
    # the drawn flow falls as the supply sags: bisect for the sag at which it is the pump's flow
    low, high = 0.0, p[index["P_SUPPLY"]]
    for _ in range(40):
        x[sag] = 0.5 * (low + high)
        if float(supply_flow(x, p)) > q_pump:
            low = x[sag]
        else:
            high = x[sag]
    x[sag] = 0.5 * (low + high)


PUMP_FLOW_RATIO = 0  # bound by hil_plant.models.compose
PUMP_SLIP = 0


def pump_flow(q_m3_s: float, p_supply_Pa: float, p: FloatArray) -> float:
    """Form at site pump_flow (a pump-limited supply: a worn pump delivers less, so the supply
    sags once the valve draws more than it gives): q_eff = r q - C_s max(p_S, 0).

    The two are alternatives (each fitted with the other at its null): a pump that gives a fixed
    share of its flow (r = PUMP_FLOW_RATIO; a slipping drive, a displacement set low), and a pump
    whose internal leakage grows with the pressure it works against (C_s = PUMP_SLIP, the laminar
    slip of worn pistons and port plate: the textbook q = D n - C_s p). A constant ratio cannot
    be both: a pump that loses a sixth of its flow at the relief setting gives nearly all of it
    when a fast move draws the supply down."""
    return q_m3_s * p[PUMP_FLOW_RATIO] - p[PUMP_SLIP] * max(p_supply_Pa, 0.0)


def line_supply_pressure(
    p_supply_Pa: float, conductance: float, p_fed_Pa: float, dp_lam_Pa: float, x: FloatArray, p: FloatArray
) -> float:
    """Form at site supply_pressure of a rig whose supply pressure is a state (the cylinder): the
    supply line's laminar and turbulent losses, in series with the open metering edge
    (``laminar_line_loss_supply_pressure``: none at R = 0)."""
    if p[SUPPLY_LINE_LOSS] <= 0.0:
        return p_supply_Pa
    return laminar_line_loss_supply_pressure(
        conductance, p_supply_Pa, p_fed_Pa, p[SUPPLY_LINE_LAMINAR], p[SUPPLY_LINE_LOSS]
    )


ACCUMULATOR_GAS = 0  # bound by hil_plant.models.compose
P_SET = 0


def accumulator_supply_stiffness(stiffness_Pa_m3: float, p_supply_Pa: float, p: FloatArray) -> float:
    """Form at site supply_stiffness (a rig whose supply pressure is a state: the cylinder): a
    gas-charged accumulator on the supply node, its gas's compliance beside the oil's (module
    docstring, ``gas_compliance``)."""
    gas_m3 = p[ACCUMULATOR_GAS]
    if gas_m3 <= 0.0:
        return stiffness_Pa_m3
    compliance = gas_compliance(p_supply_Pa, p[P_SET], gas_m3, p[SUPPLY_GAS_EXPONENT])
    return 1.0 / (1.0 / stiffness_Pa_m3 + compliance)


def line_loss(probes: tuple[float, ...], tolerance: float) -> Span:
    """R, the supply line's turbulent loss: the same physical range (0-1e17 Pa s^2/m^6) and fit
    range (0-3e15) on every rig; the probes and tolerance follow the rig's flows."""
    return Span(null=0.0, low=0.0, high=1e17, fit=(0.0, 3e15), probes=probes, tolerance=tolerance)


def _line_loss(span: Span) -> EffectParam:
    """R, under the same field on every rig (the pumped node's laminar part names it)."""
    return param(role="SUPPLY_LINE_LOSS", name="gap_supply_line_loss_Pa_s2_m6", unit="Pa s^2/m^6", span=span)


def _line_laminar(span: Span, loss: EffectParam) -> EffectParam:
    """R_l, the line's laminar loss: a shape of the line form alone (it acts with R > 0 only)."""
    return param(
        role="SUPPLY_LINE_LAMINAR",
        name="gap_supply_line_laminar_Pa_s_m3",
        unit="Pa s/m^3",
        span=span,
        magnitude=False,
        only_with=loss.name,
    )


def _gas_exponent(span: Span) -> EffectParam:
    """n, the accumulator gas's polytropic exponent: a constant of the form on every rig."""
    return param(
        role="SUPPLY_GAS_EXPONENT", name="gap_supply_gas_exponent", unit="1", span=span, fitted=False
    )


def attach(
    *,
    droop: Span,
    line_loss: Span,
    line_laminar: Span,
    accumulator: Span,
    pump_flow: Span,
    gas_exponent: Span,
    compensator_band: Span,
    sag_scale_Pa: float,
    metering_states: tuple[str, ...],
    fed_states: tuple[str, ...],
) -> Attachment:
    """A supply at a set pressure (the rig's P_SUPPLY) that sags, at the sites supply_pressure and
    effect_states, in three families fitted apart: the flow droop k_d, the line's loss R, and an
    accumulator of stiffness k_S refilled by its pump (``pump_flow``, a shape; the line's laminar
    part R_l a shape of the line form alone; the gas exponent and
    the compensator's band are constants). The sag sets the pressure the valve meters from into
    ``fed_states`` (the ports, or the lines' valve-side volumes), which with ``metering_states``
    (the spool) set the flow that drains it. A window starts with the accumulator settled on what
    the valve draws (the rig's helper ``valve_supply_flow``)."""
    sag = "supply_sag_Pa"
    loss = _line_loss(line_loss)
    return EFFECT.attachment(
        forms={"supply_pressure": supply_pressure, "effect_states": effect_states},
        params=(
            param(role="SUPPLY_DROOP", name="gap_supply_droop_Pa_s_m3", unit="Pa s/m^3", span=droop),
            loss,
            _line_laminar(line_laminar, loss),
            param(
                role="SUPPLY_ACCUMULATOR",
                name="gap_supply_accumulator_Pa_m3",
                unit="Pa/m^3",
                span=accumulator,
            ),
            param(
                role="SUPPLY_PUMP_FLOW",
                name="gap_supply_pump_flow_m3_s",
                unit="m^3/s",
                span=pump_flow,
                magnitude=False,
            ),
            _gas_exponent(gas_exponent),
            param(
                role="SUPPLY_COMPENSATOR_BAND",
                name="gap_supply_compensator_band_Pa",
                unit="Pa",
                span=compensator_band,
                fitted=False,
            ),
        ),
        states=(EffectState(role="SUPPLY_SAG", name=sag, scale=sag_scale_Pa),),
        jacobian={sag: (*fed_states, sag), **{state: (sag,) for state in (*metering_states, *fed_states)}},
        prepare=prepare,
        helpers=("valve_supply_flow",),
        alternatives=True,
    )


def attach_pumped(
    *,
    flow_ratio: Span,
    slip: Span,
    line_loss: Span,
    line_laminar: Span,
    accumulator_gas: Span,
    gas_exponent: Span,
) -> Attachment:
    """A supply node that is a state fed by a pump (the rig's P_SET its relief setting), in four
    forms fitted apart, at the sites pump_flow, supply_pressure and supply_stiffness: the pump's
    flow scaled (``flow_ratio``), a worn pump's ``slip``, the line's turbulent loss R with its
    laminar part R_l (a shape of the line form alone), and an accumulator's gas volume V_g (the
    gas exponent a constant)."""
    loss = _line_loss(line_loss)
    return EFFECT.attachment(
        forms={
            "pump_flow": pump_flow,
            "supply_pressure": line_supply_pressure,
            "supply_stiffness": accumulator_supply_stiffness,
        },
        params=(
            param(role="PUMP_FLOW_RATIO", name="gap_pump_flow_ratio", unit="1", span=flow_ratio),
            param(role="PUMP_SLIP", name="gap_pump_slip_m3_s_Pa", unit="m^3/(s Pa)", span=slip),
            loss,
            _line_laminar(line_laminar, loss),
            param(role="ACCUMULATOR_GAS", name="gap_accumulator_gas_m3", unit="m^3", span=accumulator_gas),
            _gas_exponent(gas_exponent),
        ),
        alternatives=True,
    )
