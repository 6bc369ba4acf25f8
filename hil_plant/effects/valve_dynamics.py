"""``valve_dynamics``: spool bandwidth or damping other than the valve class assumed.

    wn_eff = r_wn wn,   zeta_eff = r_zeta zeta          (second-order spool, Dasgupta eq. 3.3)

r_wn = SPOOL_WN_RATIO, r_zeta = SPOOL_ZETA_RATIO. Null: both 1.
"""

from __future__ import annotations

from hil_plant.models.base import FloatArray

SPOOL_WN_RATIO = 0  # bound by hil_plant.models.compose
SPOOL_ZETA_RATIO = 0


def spool_dynamics(wn_rad_s: float, zeta: float, p: FloatArray) -> tuple[float, float]:
    """Form at site spool_dynamics."""
    return wn_rad_s * p[SPOOL_WN_RATIO], zeta * p[SPOOL_ZETA_RATIO]
