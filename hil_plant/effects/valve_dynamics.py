"""``valve_dynamics``: spool bandwidth or damping other than the valve class assumed.

    wn_eff = r_wn wn,   zeta_eff = r_zeta zeta          (second-order spool, Dasgupta eq. 3.3)
    tau_eff = r_tau tau                                 (first-order spool, Hancu 2005)

r_wn = SPOOL_WN_RATIO, r_zeta = SPOOL_ZETA_RATIO, r_tau = SPOOL_TAU_RATIO. Null: all 1.
"""

from __future__ import annotations

from hil_plant.models.base import FloatArray
from hil_plant.models.compose import EffectParam

SPOOL_WN_RATIO = 0  # bound by hil_plant.models.compose
SPOOL_ZETA_RATIO = 0


def spool_dynamics(wn_rad_s: float, zeta: float, p: FloatArray) -> tuple[float, float]:
    """Form at site spool_dynamics."""
    return wn_rad_s * p[SPOOL_WN_RATIO], zeta * p[SPOOL_ZETA_RATIO]


SPOOL_TAU_RATIO = 0  # bound by hil_plant.models.compose


def spool_lag(tau_s: float, p: FloatArray) -> float:
    """Form at site spool_lag (a first-order spool): tau_eff = r_tau tau, r_tau = SPOOL_TAU_RATIO."""
    return tau_s * p[SPOOL_TAU_RATIO]


def tau_ratio(name: str, probes: tuple[float, ...] = (0.5, 2.0), tolerance: float = 0.1) -> EffectParam:
    """r_tau under a rig's own field name: the same physical range (0.01-100) and fit range (0.05-20)
    on every first-order spool; the probes and tolerance follow the rig's valve class."""
    return EffectParam(
        "SPOOL_TAU_RATIO",
        name,
        "1",
        1.0,
        0.01,
        100.0,
        0.05,
        20.0,
        probes=probes,
        log=True,
        tolerance=tolerance,
    )
