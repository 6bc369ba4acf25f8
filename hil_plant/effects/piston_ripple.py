"""``piston_ripple``: flow and torque ripple of a multi-piston hydrostatic unit.

    D(theta) = D (1 + a cos(k theta) + b sin(k theta)),   k = 2 N for an odd number N of pistons, N else

a = RIPPLE_COS, b = RIPPLE_SIN, N = RIPPLE_PISTONS. theta is the model's shaft angle (ANGLE_STATE),
or, with RIPPLE_ANGLE_REF on, the logged angle carried through the frame at the logged speed:
theta = REF_ANGLE + REF_SPEED (t - REF_TIME), t the clock state (a model's angle drifts from the real
shaft's by the integral of any speed error). The relative amplitude sqrt(a^2 + b^2) is of order
1/N^2 for a swash-plate unit (about 1-2 % for N = 9; Dasgupta 2006, "dynamics of the multi-piston
machine"). Null: a = b = 0.

How a real unit's ripple differs from the form, and what covers it:

- its phase against the shaft (the valve plate's timing): a and b together (any phase of the line).
- where it acts: the form scales the motor's displacement, so both its flow (D w) and its torque
  (D dp) ripple. The loading pump on the same shaft ripples at the same order (if it has as many
  pistons): its torque on the shaft is the same line, which a and b take; its flow into the pump's
  plenum is left out (the form ripples the motor only), a line in the pump pressure alone that the
  diagnosis would leave in the remainder it reports.
- how it scales: in proportion to the speed (flow) and to the pressure difference (torque), as a
  displacement ripple does; a compression ripple that grows with pressure beyond that (the
  valve plate's pre-compression at the dead centres) is left out: at one load level it is the
  same line of another amplitude, which a and b take.
- the order: 2 N for an odd number N of pistons, N else, a constant of the rig (its unit's count).
- left out: the line's harmonics (2 k, 3 k): each is a fraction of the first line's
  amplitude (itself of order 1/N^2), below what a 12-16 s log at the logged shaft angle resolves
  beside the first.
- not dynamic: the ripple is kinematic, locked to the shaft angle.
"""

from __future__ import annotations

import math

from numba import njit

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import Attachment, EffectInput, Span, param

__all__ = ["EFFECT", "attach", "displacement_ripple", "ripple_order"]

EFFECT = Effect(
    id="piston_ripple",
    description="multi-piston flow and torque ripple of the hydrostatic unit",
    roles=(
        "RIPPLE_COS",
        "RIPPLE_SIN",
        "RIPPLE_PISTONS",
        "RIPPLE_ANGLE_REF",
        "REF_ANGLE",
        "REF_SPEED",
        "REF_TIME",
        "ANGLE_STATE",
        "CLOCK",
    ),
)


@njit(cache=True)
def displacement_ripple(angle_rad: float, order: float, cos_amp: float, sin_amp: float) -> float:
    """Relative displacement 1 + a cos(k theta) + b sin(k theta)."""
    phase = order * angle_rad
    return 1.0 + cos_amp * math.cos(phase) + sin_amp * math.sin(phase)


RIPPLE_COS = 0  # bound by hil_plant.models.compose
RIPPLE_SIN = 0
RIPPLE_PISTONS = 0
RIPPLE_ANGLE_REF = 0
REF_ANGLE = 0
REF_SPEED = 0
REF_TIME = 0
ANGLE_STATE = 0
CLOCK = 0


@njit(cache=True)
def ripple_order(pistons: float) -> float:
    """Ripple periods per revolution: 2N for an odd number of pistons, N for an even one."""
    n = round(pistons)
    return 2.0 * n if n % 2 == 1 else 1.0 * n


def displacement(displacement_m3_rad: float, x: FloatArray, u: FloatArray, p: FloatArray) -> float:
    """Form at site displacement."""
    angle = x[ANGLE_STATE]
    if p[RIPPLE_ANGLE_REF] > 0.5:
        angle = u[REF_ANGLE] + u[REF_SPEED] * (x[CLOCK] - u[REF_TIME])
    return displacement_m3_rad * displacement_ripple(
        angle, ripple_order(p[RIPPLE_PISTONS]), p[RIPPLE_COS], p[RIPPLE_SIN]
    )


def attach(*, amplitude: Span, pistons: int, angle_state: str, forced_states: tuple[str, ...]) -> Attachment:
    """The ripple of a unit of ``pistons`` pistons at a rig's site displacement (whose ANGLE_STATE,
    ``angle_state``, the rig binds): a and b each of ``amplitude``, phased by the model's angle or,
    switched on, by the logged angle and speed carried through each frame (three inputs). Its
    phase reaches ``forced_states`` (the ports and the shaft through the oil stiffness): a stiff
    forcing whose Jacobian columns the W-method needs."""
    return EFFECT.attachment(
        forms={"displacement": displacement},
        params=(
            param(role="RIPPLE_COS", name="gap_ripple_cos", unit="1", span=amplitude),
            param(role="RIPPLE_SIN", name="gap_ripple_sin", unit="1", span=amplitude),
            param(
                role="RIPPLE_PISTONS",
                name="gap_ripple_pistons",
                unit="1",
                span=Span(null=pistons, low=1.0, high=31.0),
                fitted=False,
            ),
            param(
                role="RIPPLE_ANGLE_REF",
                name="gap_ripple_angle_ref",
                unit="1",
                span=Span(null=0.0, low=0.0, high=1.0),
                fitted=False,
                boolean=True,
            ),
        ),
        # the logged shaft angle and speed at the start of each frame and the frame's start time
        inputs=(
            EffectInput(role="REF_ANGLE", name="ref_angle_rad", default=0.0, low=-1e12, high=1e12),
            EffectInput(role="REF_SPEED", name="ref_speed_rad_s", default=0.0, low=-1e6, high=1e6),
            EffectInput(role="REF_TIME", name="ref_time_s", default=0.0, low=0.0, high=1e9),
        ),
        jacobian={angle_state: forced_states, "time_s": forced_states},
        clock=True,
        screen="linear",
    )
