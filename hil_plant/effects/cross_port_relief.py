"""``cross_port_relief``: relief valves across a hydrostatic motor's two ports, as real drives
carry them (a pair of cross-port reliefs, or a double relief block on the motor).

A poppet opens when the pressure difference across the ports passes its cracking pressure and
passes a flow that grows with the excess, from the high port to the low one::

    dp  = p_A - p_B
    q_r = sign(dp) K_r max(|dp| - p_c, 0)          (into port B, out of port A)

p_A, p_B the motor's port pressures (Pa); p_c = RELIEF_CRACK the cracking pressure (Pa); K_r =
RELIEF_GAIN the valve's flow gain above cracking (m^3/(s Pa); its pressure override at a flow q is
q / K_r). Null: K_r = 0 (no relief: the bare rig). The flow adds to the motor's cross-port
leakage (Dasgupta 2006 eqs. 3.4-3.5, where Ripl carries it), so it acts at the rig's site
``port_relief`` beside the leakage it parallels.

Why a rig needs it: a motor driven by its load's inertia when the valve closes pumps its outlet
volume up against the oil's stiffness (Kpm / Vm), hundreds of bar within milliseconds on the bare
equations of the paper; on a real drive the cross-port relief caps it at the setting plus the
override. It is a rig element a config switches on (``effects:`` of a plant config), not a
suspect of the gap diagnosis (``Effect.suspect``): a drive built with reliefs carries them in
its model.
"""

from __future__ import annotations

from numba import njit

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import Attachment, Span, param

__all__ = ["EFFECT", "attach", "port_relief", "relief_flow"]

EFFECT = Effect(
    id="cross_port_relief",
    description="cross-port relief valves on the motor's ports: a cracking pressure and a flow gain",
    roles=("RELIEF_CRACK", "RELIEF_GAIN"),
    suspect=False,
)

RELIEF_CRACK = 0  # bound by hil_plant.models.compose
RELIEF_GAIN = 0


@njit(cache=True)
def relief_flow(dp_Pa: float, crack_Pa: float, gain_m3_s_Pa: float) -> float:
    """q_r: the relief's flow from port A to port B at a port difference dp, m^3/s."""
    excess = abs(dp_Pa) - crack_Pa
    if gain_m3_s_Pa <= 0.0 or excess <= 0.0:
        return 0.0
    return gain_m3_s_Pa * excess if dp_Pa > 0.0 else -gain_m3_s_Pa * excess


def port_relief(p_a_Pa: float, p_b_Pa: float, p: FloatArray) -> float:
    """Form at site port_relief: the flow from port A to port B through the reliefs, m^3/s."""
    return relief_flow(p_a_Pa - p_b_Pa, p[RELIEF_CRACK], p[RELIEF_GAIN])


def attach(*, crack: Span, gain: Span) -> Attachment:
    """Cross-port reliefs at a rig's site ``port_relief``: their cracking pressure (Pa) and flow
    gain above it (m^3/(s Pa)); a rig element, not a candidate of the diagnosis."""
    return EFFECT.attachment(
        forms={"port_relief": port_relief},
        params=(
            param(role="RELIEF_CRACK", name="gap_port_relief_crack_Pa", unit="Pa", span=crack),
            param(role="RELIEF_GAIN", name="gap_port_relief_gain_m3_s_Pa", unit="m^3/(s Pa)", span=gain),
        ),
    )
