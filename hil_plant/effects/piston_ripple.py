"""``piston_ripple``: flow and torque ripple of a multi-piston hydrostatic unit.

    D(theta) = D (1 + a cos(k theta) + b sin(k theta)),   k = 2 N for an odd number N of pistons, N else

a = RIPPLE_COS, b = RIPPLE_SIN, N = RIPPLE_PISTONS. theta is the model's shaft angle (ANGLE_STATE),
or, with RIPPLE_ANGLE_REF on, the logged angle carried through the frame at the logged speed:
theta = REF_ANGLE + REF_SPEED (t - REF_TIME), t the clock state (a model's angle drifts from the real
shaft's by the integral of any speed error). Null: a = b = 0.
"""

from __future__ import annotations

from numba import njit

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.effects import displacement_ripple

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
