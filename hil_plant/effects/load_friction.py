"""``load_friction``: yield, Coulomb or hysteretic friction of the driven load (Bouc-Wen).

    T = T_y z,   z' = (w / x_y) (1 - |z|^n (beta sign(w z) + 1 - beta))     (``effects.bouc_wen_rate``)

T_y = LOAD_YIELD (force or torque), x_y = LOAD_TRAVEL (how far the load moves before it slides),
n = LOAD_SHAPE, beta = LOAD_BETA; z = LOAD_Z, a state the effect adds (|z| <= 1); w the rig's speed
state (SPEED_STATE). Null: T_y = 0.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import EffectParam
from hil_plant.models.effects import bouc_wen_rate

LOAD_YIELD = 0  # bound by hil_plant.models.compose
LOAD_TRAVEL = 0
LOAD_SHAPE = 0
LOAD_BETA = 0
LOAD_Z = 0
SPEED_STATE = 0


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


#: The Bouc-Wen shape, the same on every rig and not fitted: n = 1 (Dahl-like yield), beta 0.5.
SHAPE = EffectParam("LOAD_SHAPE", "gap_load_shape_n", "1", 1.0, 0.5, 5.0, fitted=False)
BETA = EffectParam("LOAD_BETA", "gap_load_beta", "1", 0.5, 0.0, 1.0, fitted=False)


EFFECT = Effect(
    id="load_friction",
    description="yield, Coulomb or hysteretic (Bouc-Wen) friction of the driven load",
    roles=(
        "LOAD_YIELD",
        "LOAD_TRAVEL",
        "LOAD_SHAPE",
        "LOAD_BETA",
        "LOAD_Z",
        "SPEED_STATE",
    ),
)
