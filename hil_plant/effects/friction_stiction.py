"""``friction_stiction``: breakaway friction above the Coulomb level near zero speed (Stribeck).

    T_s(w) = T_x exp(-(w / w_str)^2) tanh(w / w_reg)       added to Coulomb + viscous friction

T_x = STIC_EXCESS (breakaway above Coulomb), w_str = STIC_SPEED (Stribeck speed), w_reg the rig's
Coulomb regularisation speed (V_REG). Null: T_x = 0.

On a rig whose bare equations carry no friction of their own (a press in displacement control: its
loop was calibrated with the seals in it), the form at that site is the whole seal friction::

    T_seal(w) = T_c tanh(w / w_reg) + T_s(w)             T_c = SEAL_COULOMB; null T_c = T_x = 0
"""

from __future__ import annotations

import math

from hil_plant.models.base import FloatArray
from hil_plant.models.effects import stribeck_excess

STIC_EXCESS = 0  # bound by hil_plant.models.compose
STIC_SPEED = 0
V_REG = 0


def friction_excess(speed: float, p: FloatArray) -> float:
    """Form at site friction_excess."""
    return stribeck_excess(speed, p[STIC_EXCESS], p[STIC_SPEED], p[V_REG])


SEAL_COULOMB = 0  # bound by hil_plant.models.compose


def seal_friction(speed: float, p: FloatArray) -> float:
    """Form at site friction_excess of a rig without friction of its own: Coulomb plus breakaway."""
    return p[SEAL_COULOMB] * math.tanh(speed / p[V_REG]) + stribeck_excess(
        speed, p[STIC_EXCESS], p[STIC_SPEED], p[V_REG]
    )
