"""``bulk_modulus``: air in the oil or compliant hoses, a softer, pressure-dependent stiffness.

    K_eff(p) = r K / (1 + beta_oil x_air p_atm / p_abs^2),   p_abs = p + p_atm

x_air = BULK_AIR (free air at atmospheric pressure, volume fraction), r = BULK_RATIO (hoses),
beta_oil = BULK_OIL (``effects.air_stiffness_factor``). Null: x_air = 0, r = 1.
"""

from __future__ import annotations

from hil_plant.models.base import FloatArray
from hil_plant.models.effects import air_stiffness_factor

BULK_AIR = 0  # bound by hil_plant.models.compose
BULK_RATIO = 0
BULK_OIL = 0


def port_stiffness(stiffness_Nm5: float, p_gauge_Pa: float, p: FloatArray) -> float:
    """Form at site port_stiffness."""
    return stiffness_Nm5 * p[BULK_RATIO] * air_stiffness_factor(p_gauge_Pa, p[BULK_AIR], p[BULK_OIL])
