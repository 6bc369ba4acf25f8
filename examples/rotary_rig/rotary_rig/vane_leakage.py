"""``vane_leakage``: cross-port leakage past the vane that grows with the pressure across it, an
effect of this package's own, registered through the entry point ``hil_plant.effects``.

The vane's tip and side clearances are thin gaps between the two chambers: laminar gap flow
(Hagen-Poiseuille between parallel plates) passes Q = w h^3 dp / (12 mu l), the cube of the gap h.
Under pressure the housing and its end covers spring away from the vane, so the gap opens in
proportion to the pressure difference, h = h_0 (1 + c |dp|), and the leakage grows faster than the
nominal law G_i dp::

    Q_cross = G_i (1 + c |p_A - p_B|)^3 (p_A - p_B)

G_i the rig's cross-port conductance at no pressure (``cross_leak_m3_s_Pa``, m^3/(s Pa)), c =
VANE_GAP_GROWTH the clearance's relative growth per pascal (1/Pa). Null: c = 0 (the rig's linear
leakage). A worn or lightly built actuator holds its angle against the spring on a valve opened
wider than the nominal law asks, more so the higher the holding pressure.

Its form attaches at the rotary rig's site ``vane_leakage`` (``rotary_rig.equations``); the rig
attaches it in ``rotary_rig.effects`` with the span of c it expects.
"""

from __future__ import annotations

from numba import njit

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import Attachment, Span, param

__all__ = ["EFFECT", "attach", "gap_flow_factor"]

EFFECT = Effect(
    id="vane_leakage",
    description="leakage past the vane that grows with the pressure across it (its clearance opening)",
    roles=("VANE_GAP_GROWTH",),
)

VANE_GAP_GROWTH = 0  # bound by hil_plant.models.compose


@njit(cache=True)
def gap_flow_factor(dp_Pa: float, growth_1_Pa: float) -> float:
    """(1 + c |dp|)^3: the laminar gap flow's growth as the clearance opens under pressure."""
    opening = 1.0 + growth_1_Pa * abs(dp_Pa)
    return opening * opening * opening


def vane_leakage(conductance_m3_s_Pa: float, p_a_Pa: float, p_b_Pa: float, p: FloatArray) -> float:
    """Form at site vane_leakage: the flow from chamber A to chamber B past the vane, m^3/s."""
    dp = p_a_Pa - p_b_Pa
    if p[VANE_GAP_GROWTH] > 0.0:
        return conductance_m3_s_Pa * gap_flow_factor(dp, p[VANE_GAP_GROWTH]) * dp
    return conductance_m3_s_Pa * dp


def attach(*, growth: Span) -> Attachment:
    """The clearance's growth c at a rig's site vane_leakage (the field ``gap_vane_gap_growth_1_Pa``)."""
    return EFFECT.attachment(
        forms={"vane_leakage": vane_leakage},
        params=(param(role="VANE_GAP_GROWTH", name="gap_vane_gap_growth_1_Pa", unit="1/Pa", span=growth),),
    )
