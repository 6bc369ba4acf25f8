"""``friction_stiction``: breakaway friction above the Coulomb level near zero speed, in two forms
the diagnosis fits apart (held-out data picks one).

A static map (Stribeck), added to the rig's Coulomb and viscous friction::

    T_s(w) = T_x exp(-(w / w_str)^2) tanh(w / w_reg)

T_x = STIC_EXCESS (breakaway above Coulomb), w_str = STIC_SPEED (Stribeck speed), w_reg the rig's
Coulomb regularisation speed (V_REG). Null: T_x = 0.

Bristle dynamics (LuGre, Canudas de Wit et al. 1995, eqs. 1-4), in place of the rig's Coulomb term
T_c tanh(w / w_reg) (T_c = COULOMB, the rig's own parameter)::

    T_b = W + (sigma_1 / sigma_0) W' - T_c tanh(w / w_reg)
    W'  = sigma_0 (w - |w| W / g(w)),   g(w) = T_c + T_l exp(-(w / w_str)^2)

W = LUGRE_W, the bristles' force (a state the form adds), T_l = LUGRE_EXCESS (breakaway above
Coulomb), sigma_0 = LUGRE_STIFFNESS, sigma_1 = LUGRE_DAMPING; the Stribeck speed is shared with the
static map. Null: T_l = 0 (the bristles then carry no force and the rig's Coulomb term stands).
Sliding steadily it is the static map; at a reversal or a start from rest the drive sits on the
bristles' spring and damper first (presliding), which the static map cannot give. At a run's first
sample W is what holds the measured speed steady (the net force on a drive at rest or creeping),
within |W| <= g(0) = T_c + T_l (``bristle_limit``, a ``compose.Balance``): W' is zero at w = 0
whatever W is, so the bristles' own equation cannot say it there.

On a rig whose bare equations carry no friction of their own (a press in displacement control: its
loop was calibrated with the seals in it), the form at that site is the whole seal friction::

    T_seal(w) = T_c tanh(w / w_reg) + T_s(w)             T_c = SEAL_COULOMB; null T_c = T_x = 0
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import Balance
from hil_plant.models.effects import lugre_level, lugre_rate, stribeck_excess

STIC_EXCESS = 0  # bound by hil_plant.models.compose
STIC_SPEED = 0
V_REG = 0


def friction_excess(speed: float, x: FloatArray, p: FloatArray) -> float:
    """Form at site friction_excess."""
    return stribeck_excess(speed, p[STIC_EXCESS], p[STIC_SPEED], p[V_REG])


LUGRE_EXCESS = 0  # bound by hil_plant.models.compose
LUGRE_STIFFNESS = 0
LUGRE_DAMPING = 0
LUGRE_W = 0
COULOMB = 0
SPEED_STATE = 0


def bristle_friction_excess(speed: float, x: FloatArray, p: FloatArray) -> float:
    """Form at site friction_excess with the bristle form beside the static map."""
    excess = stribeck_excess(speed, p[STIC_EXCESS], p[STIC_SPEED], p[V_REG])
    if p[LUGRE_EXCESS] > 0.0:
        level = lugre_level(speed, p[COULOMB], p[LUGRE_EXCESS], p[STIC_SPEED])
        rate = lugre_rate(x[LUGRE_W], speed, level, p[LUGRE_STIFFNESS])
        excess += x[LUGRE_W] + p[LUGRE_DAMPING] / p[LUGRE_STIFFNESS] * rate
        excess -= p[COULOMB] * math.tanh(speed / p[V_REG])
    return excess


def bristle_states(x: FloatArray, u: FloatArray, p: FloatArray, dxdt: FloatArray) -> None:
    """Form at site effect_states: the bristle force's rate."""
    if p[LUGRE_EXCESS] > 0.0:
        speed = x[SPEED_STATE]
        level = lugre_level(speed, p[COULOMB], p[LUGRE_EXCESS], p[STIC_SPEED])
        dxdt[LUGRE_W] = lugre_rate(x[LUGRE_W], speed, level, p[LUGRE_STIFFNESS])
    else:
        dxdt[LUGRE_W] = 0.0


def bristle_limit(x: FloatArray, p: FloatArray, index: Mapping[str, int]) -> float:
    """The most force the bristles carry, the breakaway g(0) = T_c + T_l (0 with the form off): a
    run's first state balances the net force on a drive at rest or creeping with them up to it
    (``Balance``). Not g(w) at the measured speed: a piston creeping at breakaway is balanced to
    within the pressures' noise, a newton either side of g(w), and cut at g(w) it slips at once."""
    if p[index["LUGRE_EXCESS"]] <= 0.0:
        return 0.0
    return float(p[index["COULOMB"]] + p[index["LUGRE_EXCESS"]])


#: the bristle form's start balance, as every rig that attaches it declares it: its force holds the
#: rig's speed state steady at a run's first sample, within the breakaway
BRISTLE_BALANCE = Balance("LUGRE_W", "SPEED_STATE", bristle_limit)


def prepare(x: FloatArray, p: FloatArray, index: Mapping[str, int]) -> None:
    """A drive that has been moving has its bristles bent the way it slides at a window's start."""
    w, speed = index["LUGRE_W"], index["SPEED_STATE"]
    if p[index["LUGRE_EXCESS"]] > 0.0:
        v = float(x[speed])
        level = float(lugre_level(v, p[index["COULOMB"]], p[index["LUGRE_EXCESS"]], p[index["STIC_SPEED"]]))
        x[w] = level * math.tanh(v / p[index["V_REG"]])
    else:
        x[w] = 0.0


SEAL_COULOMB = 0  # bound by hil_plant.models.compose


def seal_friction(speed: float, x: FloatArray, p: FloatArray) -> float:
    """Form at site friction_excess of a rig without friction of its own: Coulomb plus breakaway."""
    return p[SEAL_COULOMB] * math.tanh(speed / p[V_REG]) + stribeck_excess(
        speed, p[STIC_EXCESS], p[STIC_SPEED], p[V_REG]
    )


EFFECT = Effect(
    id="friction_stiction",
    description="stiction/Stribeck friction of the drive at low speed: a static map or bristles",
    roles=(
        "STIC_EXCESS",
        "STIC_SPEED",
        "V_REG",
        "LUGRE_EXCESS",
        "LUGRE_STIFFNESS",
        "LUGRE_DAMPING",
        "LUGRE_W",
        "COULOMB",
        "SPEED_STATE",
        "SEAL_COULOMB",
    ),
)
