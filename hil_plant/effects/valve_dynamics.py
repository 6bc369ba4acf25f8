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

How a real valve's spool dynamics differ from the class the rig assumes, and what covers it:

- a faster or slower spool (bandwidth), or one damped otherwise: r_wn and r_zeta on a
  second-order spool (the hst), r_tau on a first-order one (the cylinder).
- a large-signal limit (the pilot stage's flow bounding the spool's speed): T_slew, fitted apart
  from r_tau on the first-order spool.
- left out: a slew limit that differs per direction (opening against closing): a pilot stage's
  two sides are ground alike, and the logs' commands are steps of both signs of similar size, on
  which one slew time and a per-direction one fit alike.
- left out: a second-order spool on the first-order rig (a valve whose position loop rings): the
  cylinder's equations carry no spool rate to add it to; its logged spool position would show it,
  so it is the next member to add where a rig's spool reading rings after a step.
- left out: a bandwidth that depends on the supply pressure or the flow forces on the spool, and
  on the oil's temperature (the pilot's viscosity): on one log at one supply pressure these are a
  constant r_wn or r_tau, which the ratios take.
- the spool's threshold and lap are ``valve_dead_band``; a ripple in its drive signal is
  ``drive_current_noise``.
"""

from __future__ import annotations

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import Attachment, Span, param

__all__ = ["EFFECT", "attach_first_order", "attach_second_order", "lag_ratio", "slew_time"]

EFFECT = Effect(
    id="valve_dynamics",
    description="spool bandwidth or damping other than the valve class assumed",
    roles=("SPOOL_WN_RATIO", "SPOOL_ZETA_RATIO", "SPOOL_TAU_RATIO", "SPOOL_SLEW_S"),
)

SPOOL_WN_RATIO = 0  # bound by hil_plant.models.compose
SPOOL_ZETA_RATIO = 0
SPOOL_TAU_RATIO = 0
SPOOL_SLEW_S = 0


def spool_dynamics(wn_rad_s: float, zeta: float, p: FloatArray) -> tuple[float, float]:
    """Form at site spool_dynamics."""
    return wn_rad_s * p[SPOOL_WN_RATIO], zeta * p[SPOOL_ZETA_RATIO]


def spool_lag(tau_s: float, p: FloatArray) -> float:
    """Form at site spool_lag (a first-order spool): tau_eff = r_tau tau, r_tau = SPOOL_TAU_RATIO."""
    return tau_s * p[SPOOL_TAU_RATIO]


def spool_rate(rate_1_s: float, p: FloatArray) -> float:
    """Form at site spool_rate: the spool's speed bounded by 1 / T_slew (module docstring)."""
    slew_s = p[SPOOL_SLEW_S]
    if slew_s <= 0.0:
        return rate_1_s
    top_1_s = 1.0 / slew_s
    return min(max(rate_1_s, -top_1_s), top_1_s)


def lag_ratio(probes: tuple[float, ...] = (0.5, 2.0), tolerance: float = 0.1) -> Span:
    """r_tau: the same physical range (0.01-100) and fit range (0.05-20) on every first-order
    spool; the probes and tolerance follow the rig's valve class."""
    return Span(
        null=1.0, low=0.01, high=100.0, fit=(0.05, 20.0), probes=probes, log=True, tolerance=tolerance
    )


def slew_time(probes: tuple[float, ...], tolerance: float) -> Span:
    """T_slew: physically up to 2 s for the full travel, searched up to 1 s; the probes and
    tolerance follow the rig's valve class (a slew time within a few of its time constants is not
    told apart from the lag)."""
    return Span(null=0.0, low=0.0, high=2.0, fit=(0.0, 1.0), probes=probes, tolerance=tolerance)


def attach_second_order(*, wn_ratio: Span, zeta_ratio: Span) -> Attachment:
    """A second-order spool's natural frequency and damping, each times its ratio (site
    spool_dynamics)."""
    return EFFECT.attachment(
        forms={"spool_dynamics": spool_dynamics},
        params=(
            param(role="SPOOL_WN_RATIO", name="gap_spool_wn_ratio", unit="1", span=wn_ratio),
            param(role="SPOOL_ZETA_RATIO", name="gap_spool_zeta_ratio", unit="1", span=zeta_ratio),
        ),
    )


def attach_first_order(*, lag: Span, lag_field: str, slew: Span | None = None) -> Attachment:
    """A first-order spool's time constant times r_tau (site spool_lag, the rig's field
    ``lag_field``), and with ``slew`` its speed bounded (site spool_rate): two families the
    diagnosis fits apart."""
    tau = param(role="SPOOL_TAU_RATIO", name=lag_field, unit="1", span=lag)
    if slew is None:
        return EFFECT.attachment(forms={"spool_lag": spool_lag}, params=(tau,))
    return EFFECT.attachment(
        forms={"spool_lag": spool_lag, "spool_rate": spool_rate},
        params=(tau, param(role="SPOOL_SLEW_S", name="gap_spool_slew_s", unit="s", span=slew)),
        alternatives=True,
    )
