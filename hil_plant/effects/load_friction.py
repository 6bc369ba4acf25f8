"""``load_friction``: yield, Coulomb or hysteretic friction of the driven load (Bouc-Wen).

    T = T_y z,   z' = (w / x_y) (1 - |z|^n (beta sign(w z) + 1 - beta))          (``bouc_wen_rate``)

T_y = LOAD_YIELD, the yield force (N) or torque (N m); x_y = LOAD_TRAVEL, the yield displacement (m)
or angle (rad): how far the load moves before it slides; n = LOAD_SHAPE (1: Dahl, 2: the MR damper's
usual choice), beta = LOAD_BETA in (0, 1], the unloading stiffness; z = LOAD_Z, a state the effect
adds (|z| <= 1, so T is bounded by T_y; for x_y -> 0 it is Coulomb friction T_y sign(w)); w the rig's
speed state (SPEED_STATE). Null: T_y = 0.

At a run's first sample z is what the measured motion says (``start_balance``, a
``compose.Balance``): a load at rest holds whatever net force the drive puts on it, so z holds the
speed state's rate at zero, within |z| <= 1; a load sliding (|w| at least the attachment's sliding
speed) sits at its sliding value sign(w). z' is zero at w = 0 whatever z is, so the hysteresis's
own equation cannot say it there. Where the speed is not a measured state (the press: its loop's
velocity is the steady state's), the steady state has zeroed the rate already and z keeps the
steady state's value.

How a real rig's load friction differs from this form, and what covers each:

- where it acts: on the driven load, inside what the drive's force or torque reading sees (the
  press's load cell, the hst's shaft load), at the site load_reaction. Friction of the drive's own
  seals, before the load cell, is ``friction_stiction``'s (its seal form on the press); a friction
  in one chamber's line is a leakage or a line loss, not this.
- its law: how sharply the force yields (Dahl n = 1 to nearly Coulomb n -> 5: LOAD_SHAPE, fitted on
  the press in [0.5, 5]), how stiffly it unloads after a reversal (LOAD_BETA, fitted on the press in
  [0, 1]), how far the load moves before it slides (LOAD_TRAVEL, fitted on every rig; -> 0 is
  Coulomb friction, its static limit). On the hst and the cylinder n and beta are constants
  (``SHAPE``, ``BETA``): their logs cross few reversals at the yield, and the two would trade off
  with the travel.
- static or dynamic: the hysteresis state z is the friction's own dynamics (presliding, the loop at
  a reversal); a static map is its limit x_y -> 0. A breakaway above the sliding level at rest
  (stiction of the load) is left out: it is ``friction_stiction``'s form, and a load's and a drive's
  breakaway act on the same speed and cannot be told apart.
- symmetric or not: left out. The form yields at +-T_y; a load that yields more one way (a rod-side
  seal, a damper valved asymmetrically) is fitted its mean yield, and the difference stays in the
  gap. On the MR damper (a symmetric damper) nothing asks for it.
- what it depends on: the speed, through z and through the rig's own viscous term (the post-yield
  viscosity of an MR damper is the rig's linear damping, which the nominal re-fit moves; a viscosity
  that thins with speed, a power law of |w|, is left out: on one run it trades off with that damping
  and with n). An MR damper's yield grows with its coil current; the press logs no current, so T_y
  is one value per diagnosis: runs at different currents are diagnosed apart. Temperature (a fluid
  warming over a long run, its yield and viscosity falling) is left out: a drift within a run is not
  a constant one can fit, and the held-out data, the run's later part, would show it as a gap.
- rate dependence beyond Bouc-Wen (Spencer's modified Bouc-Wen, a dashpot and a spring in series
  with the hysteresis and a state of their own, which rounds the loop at low speed): left out; the
  plain form explains the MR damper's real case within its noise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import partial

import numpy as np
from numba import njit

from hil_plant.effects.spec import Effect, Motion
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import Attachment, Balance, EffectState, Span, param

__all__ = ["EFFECT", "attach", "bouc_wen_rate", "start_balance"]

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


def z_limit(x: FloatArray, p: FloatArray, index: Mapping[str, int]) -> float:
    """The most |z| a load at rest holds at a run's start: 1, its yield (0 with the form off)."""
    return 1.0 if p[index["LOAD_YIELD"]] > 0.0 else 0.0


def sliding_z(x: FloatArray, p: FloatArray, index: Mapping[str, int], sliding_speed: float) -> float:
    """z of a load sliding at a run's start: sign(w) where |w| >= ``sliding_speed`` (Bouc-Wen's
    steady value while it slides), nan below (balanced then: ``z_limit``); 0 with the form off."""
    if p[index["LOAD_YIELD"]] <= 0.0:
        return 0.0
    speed = float(x[index["SPEED_STATE"]])
    return math.copysign(1.0, speed) if abs(speed) >= sliding_speed else math.nan


def start_balance(sliding_speed: float) -> Balance:
    """z at a run's first sample (module docstring): balanced at rest, sign(w) sliding."""
    return Balance(
        state="LOAD_Z",
        steadied="SPEED_STATE",
        limit=z_limit,
        sliding=partial(sliding_z, sliding_speed=sliding_speed),
    )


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
    tanh(speed / ``sliding_speed``), a run with z balanced (``start_balance``)."""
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
        balances=(start_balance(sliding_speed),),
    )
