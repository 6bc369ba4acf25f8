"""``leakage_change``: internal and external leakage other than nominal (worn clearances).

    Q_cross = f_cross (p_in - p_out) / R_cross,   Q_ext = f_ext p / R_ext          f = 1 nominal

f_cross = LEAK_CROSS_FACTOR, f_ext = LEAK_EXTERNAL_FACTOR; R_cross, R_ext the rig's resistances
(R_CROSS, R_EXTERNAL). Null: both factors 1.
"""

from __future__ import annotations

from hil_plant.models.base import FloatArray

LEAK_CROSS_FACTOR = 0  # bound by hil_plant.models.compose
LEAK_EXTERNAL_FACTOR = 0
R_EXTERNAL = 0
R_CROSS = 0


def leakage(p_in_Pa: float, p_out_Pa: float, p: FloatArray) -> tuple[float, float, float]:
    """Form at site leakage: (external at the inlet, external at the outlet, cross-port), m^3/s."""
    leak_in = p[LEAK_EXTERNAL_FACTOR] * p_in_Pa / p[R_EXTERNAL]
    leak_out = p[LEAK_EXTERNAL_FACTOR] * p_out_Pa / p[R_EXTERNAL]
    leak_cross = p[LEAK_CROSS_FACTOR] * (p_in_Pa - p_out_Pa) / p[R_CROSS]
    return leak_in, leak_out, leak_cross
