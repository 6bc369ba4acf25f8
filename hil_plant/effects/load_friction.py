"""``load_friction``: yield, Coulomb or hysteretic friction of the driven load (Bouc-Wen).

    T = T_y z,   z' = (w / x_y) (1 - |z|^n (beta sign(w z) + 1 - beta))          (``bouc_wen_rate``)

T_y = LOAD_YIELD, the yield force (N) or torque (N m); x_y = LOAD_TRAVEL, the yield displacement (m)
or angle (rad): how far the load moves before it slides; n = LOAD_SHAPE (1: Dahl, 2: the MR damper's
usual choice), beta = LOAD_BETA in (0, 1], the unloading stiffness; z = LOAD_Z, a state the effect
adds (|z| <= 1, so T is bounded by T_y; for x_y -> 0 it is Coulomb friction T_y sign(w)); w the rig's
speed state (SPEED_STATE). Null: T_y = 0.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import partial

import numpy as np
from numba import njit

from hil_plant.effects.spec import Effect, Motion
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import Attachment, EffectState, Span, param

__all__ = ["EFFECT", "attach", "bouc_wen_rate"]

EFFECT = Effect(
    id="load_friction",
    description="yield, Coulomb or hysteretic (Bouc-Wen) friction of the driven load",
    roles=("LOAD_YIELD", "LOAD_TRAVEL", "LOAD_SHAPE", "LOAD_BETA", "LOAD_Z", "SPEED_STATE"),
)

LOAD_YIELD = 0  # bound by hil_plant.models.compose
LOAD_TRAVEL = 0
LOAD_SHAPE = 0
LOAD_BETA = 0
LOAD_Z = 0
SPEED_STATE = 0


@njit(cache=True)
def bouc_wen_rate(z: float, speed: float, yield_travel: float, shape_n: float, beta: float) -> float:
    """dz/dt of the normalised Bouc-Wen hysteresis; z stays in [-1, 1]."""
    if yield_travel <= 0.0:
        return 0.0
    sign_vz = 1.0 if speed * z >= 0.0 else -1.0
    magnitude = abs(z) ** shape_n
    return speed / yield_travel * (1.0 - magnitude * (beta * sign_vz + 1.0 - beta))


def load_reaction(x: FloatArray, p: FloatArray) -> float:
    """Form at site load_reaction."""
    return p[LOAD_YIELD] * x[LOAD_Z]


def effect_states(x: FloatArray, u: FloatArray, p: FloatArray, dxdt: FloatArray) -> None:
    """Form at site effect_states: the hysteresis state's rate."""
    if p[LOAD_YIELD] > 0.0:
        dxdt[LOAD_Z] = bouc_wen_rate(x[LOAD_Z], x[SPEED_STATE], p[LOAD_TRAVEL], p[LOAD_SHAPE], p[LOAD_BETA])
    else:
        dxdt[LOAD_Z] = 0.0


def prepare(x: FloatArray, p: FloatArray, index: Mapping[str, int], sliding_speed: float) -> None:
    """A load that has been moving is sliding at a window's start: z sits at sign(speed)."""
    z, speed = index["LOAD_Z"], index["SPEED_STATE"]
    x[z] = float(np.tanh(x[speed] / sliding_speed)) if p[index["LOAD_YIELD"]] > 0.0 else 0.0


#: The Bouc-Wen shape where a rig does not fit it: n = 1 (a Dahl-like yield), beta 0.5.
SHAPE = Span(null=1.0, low=0.5, high=5.0)
BETA = Span(null=0.5, low=0.0, high=1.0)


def attach(
    *,
    motion: Motion,
    speed_state: str,
    yield_level: Span,
    travel: Span,
    sliding_speed: float,
    shape: Span | None = None,
    beta: Span | None = None,
) -> Attachment:
    """The load's friction at the sites load_reaction and effect_states of a drive whose speed is
    ``speed_state``: its yield force or torque (the magnitude) and yield travel (a shape); the
    Bouc-Wen ``shape`` n and ``beta`` are fitted where given (an MR damper, whose loop varies with
    its coil current), constants (:data:`SHAPE`, :data:`BETA`) otherwise. A window starts with z at
    tanh(speed / ``sliding_speed``)."""
    return EFFECT.attachment(
        forms={"load_reaction": load_reaction, "effect_states": effect_states},
        params=(
            param(
                role="LOAD_YIELD",
                name=f"gap_load_yield_{motion.force_tag}",
                unit=motion.force,
                span=yield_level,
            ),
            param(
                role="LOAD_TRAVEL",
                name=f"gap_load_yield_{motion.travel_tag}",
                unit=motion.travel,
                span=travel,
                magnitude=False,
            ),
            param(
                role="LOAD_SHAPE",
                name="gap_load_shape_n",
                unit="1",
                span=SHAPE if shape is None else shape,
                magnitude=False,
                fitted=shape is not None,
            ),
            param(
                role="LOAD_BETA",
                name="gap_load_beta",
                unit="1",
                span=BETA if beta is None else beta,
                magnitude=False,
                fitted=beta is not None,
            ),
        ),
        states=(EffectState(role="LOAD_Z", name="load_z", scale=1.0, lower=-1.0),),
        jacobian={speed_state: ("load_z",), "load_z": (speed_state, "load_z")},
        prepare=partial(prepare, sliding_speed=sliding_speed),
    )
