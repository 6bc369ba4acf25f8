"""``line_dynamics``: fluid inertia in the lines between the valve and the actuator's ports.

Each port volume is split in two halves joined by a line of inertance L = rho l / A (kg/m^4) and
laminar resistance R::

    p_A' = 2K (V1 - q_a),   Pmi' = 2K (q_a - ...),   q_a' = (p_A - Pmi - R q_a) / L
    p_B' = 2K (q_b - V2),   Pmo' = 2K (... - q_b),   q_b' = (Pmo - p_B - R q_b) / L

L = LINE_INERTANCE, R = LINE_RESISTANCE; p_A, q_a, p_B, q_b the states LINE_PA, LINE_QA, LINE_PB,
LINE_QB it adds; K the port stiffness at each volume's pressure (the rig's site port_stiffness,
from PORT_STIFFNESS). The valve then meters against the valve-side pressures. The option changes the
structure, so it is switched on by L > 0 (null: L = 0, the lines' states frozen).

How a real rig's lines differ from this form, and what covers it:

- *Where it acts*: between the valve and each of the motor's ports, both lines alike (one L, one
  R). Lines of different lengths are left out: the ports' own volumes and the line's resonance are
  seen through the two port pressures together, and over a log one L (its resonance's frequency)
  is what they tell apart.
- *Its law*: the inertance L = rho l / A is the magnitude (fitted). Its resistance is laminar, R q,
  a constant of the form (not fitted): a turbulent part R_t q |q| (the fittings and bends) is left
  out, as it is a loss in series with the metering edge, which in the steady flow of a log is the
  supply line's (``supply_pressure_droop``, whose line carries R_l q + R q |q|) and the valve's
  gain's; what is left of it, the resonance's damping, a 12-16 s log at 1 kHz shows in the few
  cycles after each step, too few to fit a law apart from the damping a laminar R already gives.
- *Symmetry*: the same in either direction (a line has no preferred one).
- *Dynamics of its own*: the line's inertia and the valve-side volumes, a pair of states per
  line; the frequency-dependent friction of a transmission line (its higher modes) is left out:
  above the first mode it is beyond the spool's bandwidth.
- *What it depends on*: the flow and the pressures; the oil's stiffness at the valve side follows
  the rig's port_stiffness site (so air in the oil acts there too); temperature (viscosity in R)
  is left out with R.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from numba import njit

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import Attachment, EffectState, Span, param
from hil_plant.models.fluid import pressure_rate

__all__ = ["EFFECT", "attach", "line_flow_rate"]

EFFECT = Effect(
    id="line_dynamics",
    description="fluid inertia in the lines between valve and actuator",
    roles=(
        "LINE_INERTANCE",
        "LINE_RESISTANCE",
        "LINE_PA",
        "LINE_QA",
        "LINE_PB",
        "LINE_QB",
        "PORT_A_STATE",
        "PORT_B_STATE",
        "PORT_STIFFNESS",
        "P_CAVITATION",
    ),
)


@njit(cache=True)
def line_flow_rate(
    p_up_Pa: float, p_down_Pa: float, q_m3_s: float, inertance_kg_m4: float, resistance_Nsm5: float
) -> float:
    """dq/dt of the flow in a line of inertance L and laminar resistance R."""
    return (p_up_Pa - p_down_Pa - resistance_Nsm5 * q_m3_s) / inertance_kg_m4


LINE_INERTANCE = 0  # bound by hil_plant.models.compose
LINE_RESISTANCE = 0
LINE_PA = 0
LINE_QA = 0
LINE_PB = 0
LINE_QB = 0
PORT_A_STATE = 0
PORT_B_STATE = 0
PORT_STIFFNESS = 0
P_CAVITATION = 0
site_port_stiffness: Any = None


def valve_port_pressures(x: FloatArray, p: FloatArray) -> tuple[float, float]:
    """Form at site valve_port_pressures: the valve-side pressures when the lines are on."""
    if p[LINE_INERTANCE] > 0.0:
        return x[LINE_PA], x[LINE_PB]
    return x[PORT_A_STATE], x[PORT_B_STATE]


def port_flows(
    x: FloatArray, p: FloatArray, q_in: float, q_out: float, dxdt: FloatArray
) -> tuple[float, float, float]:
    """Form at site port_flows: the line flows into the ports, which hold half their volume."""
    if p[LINE_INERTANCE] <= 0.0:
        dxdt[LINE_PA] = 0.0
        dxdt[LINE_QA] = 0.0
        dxdt[LINE_PB] = 0.0
        dxdt[LINE_QB] = 0.0
        return q_in, q_out, 1.0
    p_va, q_a, p_vb, q_b = x[LINE_PA], x[LINE_QA], x[LINE_PB], x[LINE_QB]
    k_va = site_port_stiffness(2.0 * p[PORT_STIFFNESS], p_va, p)
    k_vb = site_port_stiffness(2.0 * p[PORT_STIFFNESS], p_vb, p)
    pcav = p[P_CAVITATION]
    dxdt[LINE_PA] = pressure_rate(k_va, p_va, pcav, q_in - q_a)
    dxdt[LINE_QA] = line_flow_rate(p_va, x[PORT_A_STATE], q_a, p[LINE_INERTANCE], p[LINE_RESISTANCE])
    dxdt[LINE_PB] = pressure_rate(k_vb, p_vb, pcav, q_b - q_out)
    dxdt[LINE_QB] = line_flow_rate(x[PORT_B_STATE], p_vb, q_b, p[LINE_INERTANCE], p[LINE_RESISTANCE])
    return q_a, q_b, 2.0


def prepare(
    x: FloatArray,
    p: FloatArray,
    index: Mapping[str, int],
    valve_flows: Callable[[FloatArray, FloatArray], Any],
) -> None:
    """At a window's start the lines carry what the valve passes, at the ports' pressures."""
    x[index["LINE_PA"]] = x[index["PORT_A_STATE"]]
    x[index["LINE_PB"]] = x[index["PORT_B_STATE"]]
    q_in, q_out = valve_flows(x, p)
    x[index["LINE_QA"]] = q_in
    x[index["LINE_QB"]] = q_out


def attach(
    *,
    inertance: Span,
    resistance: Span,
    spool_state: str,
    port_states: tuple[str, str],
    pressure_scale_Pa: float,
    flow_scale_m3_s: float,
    cavitation_floor_Pa: float,
) -> Attachment:
    """Lines between a rig's valve and its ports A and B (``port_states``, the rig's states that
    the site valve_port_pressures binds as PORT_A_STATE, PORT_B_STATE): their inertance L (the
    magnitude, on at L > 0) and laminar resistance R (a constant), and the four states they add,
    the valve-side pressures (held above ``-cavitation_floor_Pa``, starting at the ports') and the
    lines' flows. A window starts with the lines carrying what the valve passes (the rig's helper
    ``valve_port_flows``)."""
    a, b = port_states
    pa, qa, pb, qb = "p_valve_a_Pa", "q_line_a_m3_s", "p_valve_b_Pa", "q_line_b_m3_s"
    return EFFECT.attachment(
        forms={"valve_port_pressures": valve_port_pressures, "port_flows": port_flows},
        params=(
            param(role="LINE_INERTANCE", name="gap_line_inertance_kg_m4", unit="kg/m^4", span=inertance),
            param(
                role="LINE_RESISTANCE",
                name="gap_line_resistance_Nsm5",
                unit="N s/m^5",
                span=resistance,
                fitted=False,
            ),
        ),
        states=(
            EffectState(
                role="LINE_PA", name=pa, scale=pressure_scale_Pa, lower=-cavitation_floor_Pa, initial_from=a
            ),
            EffectState(role="LINE_QA", name=qa, scale=flow_scale_m3_s),
            EffectState(
                role="LINE_PB", name=pb, scale=pressure_scale_Pa, lower=-cavitation_floor_Pa, initial_from=b
            ),
            EffectState(role="LINE_QB", name=qb, scale=flow_scale_m3_s),
        ),
        jacobian={
            spool_state: (pa, pb),
            a: (pa, qa, pb),
            b: (pa, pb, qb),
            pa: (a, b, pa, qa, pb),
            qa: (a, pa, qa),
            pb: (a, b, pa, pb, qb),
            qb: (b, pb, qb),
        },
        prepare=prepare,
        helpers=("valve_port_flows",),
    )
