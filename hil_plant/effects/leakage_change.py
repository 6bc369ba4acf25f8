"""``leakage_change``: internal and external leakage other than nominal (worn clearances).

    Q_cross = f_cross (p_in - p_out) / R_cross,   Q_ext = f_ext p / R_ext          f = 1 nominal

f_cross = LEAK_CROSS_FACTOR, f_ext = LEAK_EXTERNAL_FACTOR; R_cross, R_ext the rig's resistances
(R_CROSS, R_EXTERNAL). Null: both factors 1. As conductances (a valve's null leakage g, a piston's
cross-port leakage k)::

    g_eff = f_null g,   k_eff = k + k_added          f_null = LEAK_NULL_FACTOR, k_added = LEAK_CROSS_ADDED
"""

from __future__ import annotations

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import Attachment, Span, param

__all__ = ["ACTS_ON", "EFFECT", "attach", "attach_conductances"]

EFFECT = Effect(
    id="leakage_change",
    description="internal and external leakage other than nominal (wear)",
    roles=(
        "LEAK_CROSS_FACTOR",
        "LEAK_EXTERNAL_FACTOR",
        "R_EXTERNAL",
        "R_CROSS",
        "LEAK_NULL_FACTOR",
        "LEAK_CROSS_ADDED",
    ),
)

#: What each parameter does to the rig quantity its site binds under a role: a factor on that
#: quantity's leakage conductance (a resistance's 1 / R), or a conductance added to it. A ``leakage``
#: fault on that quantity is this effect (``hil_plant.faults.plant.Leakage``).
ACTS_ON: dict[str, tuple[str, str]] = {
    "LEAK_CROSS_FACTOR": ("R_CROSS", "factor"),
    "LEAK_EXTERNAL_FACTOR": ("R_EXTERNAL", "factor"),
    "LEAK_NULL_FACTOR": ("G_NULL", "factor"),
    "LEAK_CROSS_ADDED": ("K_CROSS", "added"),
}

LEAK_CROSS_FACTOR = 0  # bound by hil_plant.models.compose
LEAK_EXTERNAL_FACTOR = 0
R_EXTERNAL = 0
R_CROSS = 0
LEAK_NULL_FACTOR = 0
LEAK_CROSS_ADDED = 0


def leakage(p_in_Pa: float, p_out_Pa: float, p: FloatArray) -> tuple[float, float, float]:
    """Form at site leakage: (external at the inlet, external at the outlet, cross-port), m^3/s."""
    leak_in = p[LEAK_EXTERNAL_FACTOR] * p_in_Pa / p[R_EXTERNAL]
    leak_out = p[LEAK_EXTERNAL_FACTOR] * p_out_Pa / p[R_EXTERNAL]
    leak_cross = p[LEAK_CROSS_FACTOR] * (p_in_Pa - p_out_Pa) / p[R_CROSS]
    return leak_in, leak_out, leak_cross


def leakage_conductances(g_null_m3_s_Pa: float, k_cross_m3_s_Pa: float, p: FloatArray) -> tuple[float, float]:
    """Form at site leakage_conductances (a valve's null leakage and a piston's cross-port
    leakage as conductances): g_eff = f_null g, k_eff = k + k_added."""
    return g_null_m3_s_Pa * p[LEAK_NULL_FACTOR], k_cross_m3_s_Pa + p[LEAK_CROSS_ADDED]


def attach(*, cross_factor: Span, external_factor: Span) -> Attachment:
    """Leakage through a rig's resistances (site leakage, whose R_CROSS and R_EXTERNAL the rig
    binds): the cross-port and external flows times their factors."""
    return EFFECT.attachment(
        forms={"leakage": leakage},
        params=(
            param(role="LEAK_CROSS_FACTOR", name="gap_cross_leak_factor", unit="1", span=cross_factor),
            param(
                role="LEAK_EXTERNAL_FACTOR", name="gap_external_leak_factor", unit="1", span=external_factor
            ),
        ),
    )


def attach_conductances(*, cross_added: Span, null_factor: Span) -> Attachment:
    """Leakage as conductances (site leakage_conductances): a cross-port conductance added past the
    piston (m^3/(s Pa)), and the valve's null leakage times a factor."""
    return EFFECT.attachment(
        forms={"leakage_conductances": leakage_conductances},
        params=(
            param(
                role="LEAK_CROSS_ADDED", name="gap_cross_leak_m3_s_Pa", unit="m^3/(s Pa)", span=cross_added
            ),
            param(role="LEAK_NULL_FACTOR", name="gap_null_leak_factor", unit="1", span=null_factor),
        ),
    )
