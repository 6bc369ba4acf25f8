"""``supply_pressure_droop``: a supply that sags with the flow drawn, in the families a rig shows,
fitted apart where a rig carries more than one (held-out data picks one):

    flow droop:       p_S,eff = p_S - k_d q_S,   q_S = K x g(p_S,eff - p_port)   solved for q_S
                      (a pressure-compensated pump's droop, ``effects.drooped_supply_pressure``)
    line resistance:  p_S,eff = p_S - R q_S |q_S|                 (``effects.line_loss_supply_pressure``)
                      a long or narrow supply line, turbulent: in series with the metering edge
    accumulator:      p_S,eff = p_S - s,   s' = k(p) (q_S - q_pump min(s / b, 1))
                      k(p) = k_S (p_abs / p_S,abs)^(1 + 1/n)       (``effects.accumulator_sag_rate``)
                      a gas-charged volume: the pressure falls with the volume drawn (the gas law,
                      exponent n), and the pump refills it at its flow q_pump, its compensator
                      throttling over the band b as the set pressure returns; with a small gas
                      volume (large k_S) it is the pump-limited supply, a pump of limited flow
                      feeding a relieved volume

k_d = SUPPLY_DROOP (Pa s/m^3), R = SUPPLY_LINE_LOSS (Pa s^2/m^6), k_S = SUPPLY_ACCUMULATOR (Pa/m^3,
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
trace.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import EffectParam
from hil_plant.models.effects import (
    accumulator_sag_rate,
    drooped_supply_pressure,
    gas_compliance,
    laminar_line_loss_supply_pressure,
    line_loss_supply_pressure,
)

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


def line_loss(probes: tuple[float, ...], tolerance: float) -> EffectParam:
    """R, the supply line's turbulent loss: the same physical range (0-1e17 Pa s^2/m^6) and fit
    range (0-3e15) on every rig; the probes and tolerance follow the rig's flows."""
    return EffectParam(
        "SUPPLY_LINE_LOSS",
        "gap_supply_line_loss_Pa_s2_m6",
        "Pa s^2/m^6",
        0.0,
        0.0,
        1e17,
        0.0,
        3e15,
        probes=probes,
        tolerance=tolerance,
    )


def supply_pressure(
    p_supply_Pa: float, conductance: float, p_fed_Pa: float, dp_lam_Pa: float, x: FloatArray, p: FloatArray
) -> float:
    """Form at site supply_pressure: the accumulator's sag, then the line's loss, then the droop."""
    if p[SUPPLY_ACCUMULATOR] > 0.0:
        p_supply_Pa = p_supply_Pa - x[SUPPLY_SAG]
    if p[SUPPLY_LINE_LOSS] > 0.0:
        p_supply_Pa = line_loss_supply_pressure(conductance, p_supply_Pa, p_fed_Pa, p[SUPPLY_LINE_LOSS])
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
