"""``valve_dynamics``: spool bandwidth or damping other than the valve class assumed.

    wn_eff = r_wn wn,   zeta_eff = r_zeta zeta          (second-order spool, Dasgupta eq. 3.3)
    tau_eff = r_tau tau                                 (first-order spool, Hancu 2005)
    xs' = clip(xs'_lin, -1/T_slew, 1/T_slew)            (a slew-limited spool, T_slew > 0)

r_wn = SPOOL_WN_RATIO, r_zeta = SPOOL_ZETA_RATIO, r_tau = SPOOL_TAU_RATIO. Null: all 1.
T_slew = SPOOL_SLEW_S (s): the time the spool takes for its full travel at the most its pilot stage
can drive it, so 1/T_slew its top speed (fraction of full travel per second); xs'_lin the speed the
spool's linear dynamics ask for. A valve's small-signal bandwidth (its time constant) and its
large-signal response differ: a pilot stage that runs out of flow moves the spool at a bounded
speed whatever the error, which shows on large fast commands only. Null: T_slew = 0 (no limit).
"""

from __future__ import annotations

from hil_plant.effects.spec import Effect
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


SPOOL_SLEW_S = 0  # bound by hil_plant.models.compose


def spool_rate(rate_1_s: float, p: FloatArray) -> float:
    """Form at site spool_rate: the spool's speed bounded by 1 / T_slew (module docstring)."""
    slew_s = p[SPOOL_SLEW_S]
    if slew_s <= 0.0:
        return rate_1_s
    top_1_s = 1.0 / slew_s
    return min(max(rate_1_s, -top_1_s), top_1_s)


def slew_time(name: str, probes: tuple[float, ...], tolerance: float) -> EffectParam:
    """T_slew under a rig's own field name: physically up to 2 s for the full travel, searched up to
    1 s; the probes and tolerance follow the rig's valve class (a slew time within a few of its time
    constants is not told apart from the lag)."""
    return EffectParam("SPOOL_SLEW_S", name, "s", 0.0, 0.0, 2.0, 0.0, 1.0, probes=probes, tolerance=tolerance)


EFFECT = Effect(
    id="valve_dynamics",
    description="spool bandwidth or damping other than the valve class assumed",
    roles=(
        "SPOOL_WN_RATIO",
        "SPOOL_ZETA_RATIO",
        "SPOOL_TAU_RATIO",
        "SPOOL_SLEW_S",
    ),
)
