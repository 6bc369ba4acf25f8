"""``friction_stiction``: breakaway friction above the Coulomb level near zero speed, in two forms
the diagnosis fits apart (held-out data picks one).

A static map (Stribeck), added to the rig's Coulomb and viscous friction::

    T_s(w) = T_x exp(-|w / w_str|^delta) tanh(w / w_reg)

T_x = STIC_EXCESS (breakaway above Coulomb), w_str = STIC_SPEED (Stribeck speed), delta =
STIC_SHAPE (the Stribeck curve's exponent: 2 Gaussian, 1 exponential, Armstrong-Helouvry 1991
gives 0.5 .. 2 for lubricated contacts; a shape of the static map alone), w_reg the rig's Coulomb
regularisation speed (V_REG). Null: T_x = 0 (delta = 2, the Gaussian curve).

Bristle dynamics (LuGre, Canudas de Wit et al. 1995, eqs. 1-4), in place of the rig's Coulomb term
T_c tanh(w / w_reg) (T_c = COULOMB, the rig's own parameter)::

    T_b = W + (sigma_1 / sigma_0) W' - T_c tanh(w / w_reg)
    W'  = sigma_0 (w - |w| W / g(w)),   g(w) = T_c + T_l exp(-(w / w_str)^2)

W = LUGRE_W, the bristles' force sigma_0 z (a state the form adds; N or N m, z their mean
deflection), T_l = LUGRE_EXCESS (breakaway above Coulomb), sigma_0 = LUGRE_STIFFNESS (N/m or
N m/rad), sigma_1 = LUGRE_DAMPING (N s/m or N m s/rad); the Stribeck speed is shared with the
static map. Null: T_l = 0 (the bristles then carry no force and the rig's Coulomb term stands).
Sliding steadily it is the static map; at a reversal or a start from rest the drive sits on the
bristles' spring and damper first (presliding), which the static map cannot give. At a run's first
sample W is what holds the measured speed steady (the net force on a drive at rest or creeping),
within |W| <= g(0) = T_c + T_l (``bristle_limit``, a ``compose.Balance``): W' is zero at w = 0
whatever W is, so the bristles' own equation cannot say it there.

On a rig whose bare equations carry no friction of their own (a press in displacement control: its
loop was calibrated with the seals in it), the form at that site is the whole seal friction::

    T_seal(w) = T_c tanh(w / w_reg) + T_s(w)             T_c = SEAL_COULOMB; null T_c = T_x = 0

(its Stribeck curve Gaussian, delta = 2: the press's seal friction is the MR damper's neighbour,
and its one real case is fitted with the curve as it is).

How a real drive's breakaway differs from the Gaussian static map, and what covers it:

- the Stribeck curve's shape (how fast the friction falls from breakaway to Coulomb with speed):
  its exponent delta, fitted with the static map within 0.5 .. 2.5 (physical 0.3 .. 3), started at
  the Gaussian 2; the Stribeck speed w_str where it falls.
- presliding (a stiffness and damping before gross sliding) and frictional lag (the friction
  following the speed with a delay): the bristle form, a state of its own.
- left out: a breakaway that differs per direction (a seal lipped one way, a rod side's seal
  against a bore side's): on the cylinder's and the hst's logs a one-sided breakaway moves the
  reversals on one side only, which a load force (the cylinder) or a cross-port leak (the hst)
  offsets as well, so a per-direction shape fits noise; kept out of the fits.
- left out: a breakaway that grows with dwell time at rest (rising static friction) or with the
  pressure on the seals: a 12-16 s log holds a few dwells of similar length at one pressure
  level, from which neither dependence can be told from the breakaway itself.
- left out: temperature: a log is short against the oil's and seals' thermal time constants.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from numba import njit

from hil_plant.effects.spec import Effect, Motion
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import Attachment, Balance, EffectState, Span, param

__all__ = [
    "EFFECT",
    "STRIBECK_EXPONENT",
    "Bristles",
    "attach",
    "attach_seal",
    "lugre_level",
    "lugre_rate",
    "stribeck_excess",
]

EFFECT = Effect(
    id="friction_stiction",
    description="stiction/Stribeck friction of the drive at low speed: a static map or bristles",
    roles=(
        "STIC_EXCESS",
        "STIC_SPEED",
        "STIC_SHAPE",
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


@njit(cache=True)
def stribeck_excess(
    speed: float, breakaway_excess: float, v_stribeck: float, v_reg: float, exponent: float = 2.0
) -> float:
    """T_s(w): friction above the Coulomb level near zero speed (the static map), its Stribeck
    curve exp(-|w / w_str|^delta) of the given exponent delta."""
    if breakaway_excess <= 0.0 or v_stribeck <= 0.0:
        return 0.0
    ratio = speed / v_stribeck
    # the Gaussian curve as a product: the bare form's arithmetic, bit for bit
    decay = ratio * ratio if exponent == 2.0 else abs(ratio) ** exponent
    return breakaway_excess * math.exp(-decay) * math.tanh(speed / v_reg)


@njit(cache=True)
def lugre_level(speed: float, coulomb: float, breakaway_excess: float, v_stribeck: float) -> float:
    """g(w) of the bristle form: the force it settles to sliding at ``speed``."""
    ratio = speed / v_stribeck
    return coulomb + breakaway_excess * math.exp(-ratio * ratio)


@njit(cache=True)
def lugre_rate(bristle_force: float, speed: float, level: float, stiffness: float) -> float:
    """W' of the bristles' force W = sigma_0 z."""
    if level <= 0.0:
        return 0.0
    return stiffness * (speed - abs(speed) * bristle_force / level)


STIC_EXCESS = 0  # bound by hil_plant.models.compose
STIC_SPEED = 0
STIC_SHAPE = 0
V_REG = 0


def friction_excess(speed: float, x: FloatArray, p: FloatArray) -> float:
    """Form at site friction_excess."""
    return stribeck_excess(speed, p[STIC_EXCESS], p[STIC_SPEED], p[V_REG], p[STIC_SHAPE])


LUGRE_EXCESS = 0  # bound by hil_plant.models.compose
LUGRE_STIFFNESS = 0
LUGRE_DAMPING = 0
LUGRE_W = 0
COULOMB = 0
SPEED_STATE = 0


def bristle_friction_excess(speed: float, x: FloatArray, p: FloatArray) -> float:
    """Form at site friction_excess with the bristle form beside the static map."""
    excess = stribeck_excess(speed, p[STIC_EXCESS], p[STIC_SPEED], p[V_REG], p[STIC_SHAPE])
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
BRISTLE_BALANCE = Balance(state="LUGRE_W", steadied="SPEED_STATE", limit=bristle_limit)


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


@dataclass(frozen=True, kw_only=True)
class Bristles:
    """The bristle form's own shapes: the bristles' stiffness sigma_0 and damping sigma_1 (a rig's
    seals' or bearings'), and the bristle force's typical magnitude (its state's scale)."""

    stiffness: Span
    damping: Span
    force_scale: float


#: The Stribeck curve's exponent delta, the same on every drive: 2 (Gaussian) as the bare form has
#: it; lubricated contacts show 0.5 .. 2 (Armstrong-Helouvry 1991), searched a little beyond.
STRIBECK_EXPONENT = Span(null=2.0, low=0.3, high=3.0, fit=(0.5, 2.5), start=2.0, log=True)


def attach(
    *,
    motion: Motion,
    speed_state: str,
    breakaway: Span,
    stribeck_speed: Span,
    bristles: Bristles | None = None,
) -> Attachment:
    """Breakaway friction at the site friction_excess of a drive whose speed is ``speed_state``:
    the static map (its Stribeck curve's exponent a shape of its own, ``gap_stribeck_exponent``),
    and with ``bristles`` the bristle form beside it (its force a state, fitted
    apart from the map: the same ``breakaway`` above Coulomb, carried by the bristles)."""
    excess = param(
        role="STIC_EXCESS", name=f"gap_stiction_excess_{motion.force_tag}", unit=motion.force, span=breakaway
    )
    speed = param(
        role="STIC_SPEED",
        name=f"gap_stribeck_speed_{motion.speed_tag}",
        unit=motion.speed,
        span=stribeck_speed,
        magnitude=False,
    )
    # the Stribeck curve's exponent shapes the static map alone: the bristles' level keeps its own
    exponent = param(
        role="STIC_SHAPE",
        name="gap_stribeck_exponent",
        unit="1",
        span=STRIBECK_EXPONENT,
        magnitude=False,
        only_with=excess.name,
    )
    if bristles is None:
        return EFFECT.attachment(forms={"friction_excess": friction_excess}, params=(excess, speed, exponent))
    carried = param(
        role="LUGRE_EXCESS", name=f"gap_bristle_excess_{motion.force_tag}", unit=motion.force, span=breakaway
    )
    shapes = (
        param(
            role="LUGRE_STIFFNESS",
            name=f"gap_bristle_stiffness_{motion.stiffness_tag}",
            unit=motion.stiffness,
            span=bristles.stiffness,
            magnitude=False,
            only_with=carried.name,
        ),
        param(
            role="LUGRE_DAMPING",
            name=f"gap_bristle_damping_{motion.damping_tag}",
            unit=motion.damping,
            span=bristles.damping,
            magnitude=False,
            only_with=carried.name,
        ),
    )
    force = f"bristle_{motion.force_word}_{motion.force_tag}"
    return EFFECT.attachment(
        forms={"friction_excess": bristle_friction_excess, "effect_states": bristle_states},
        params=(excess, carried, speed, *shapes, exponent),
        states=(EffectState(role="LUGRE_W", name=force, scale=bristles.force_scale),),
        jacobian={speed_state: (force,), force: (speed_state, force)},
        prepare=prepare,
        # a drive logged still or creeping has its seals holding the net force on it
        balances=(BRISTLE_BALANCE,),
        alternatives=True,
    )


def attach_seal(
    *, motion: Motion, coulomb: Span, breakaway: Span, stribeck_speed: Span, regularisation: Span
) -> Attachment:
    """The whole seal friction at the site friction_excess of a rig whose equations carry none:
    its Coulomb level (the magnitude), the breakaway above it and the Stribeck speed (shapes), and
    the Coulomb term's regularisation speed (a constant: the rig has no friction law to take it
    from)."""
    return EFFECT.attachment(
        forms={"friction_excess": seal_friction},
        params=(
            param(
                role="SEAL_COULOMB",
                name=f"gap_seal_coulomb_{motion.force_tag}",
                unit=motion.force,
                span=coulomb,
            ),
            param(
                role="STIC_EXCESS",
                name=f"gap_seal_breakaway_excess_{motion.force_tag}",
                unit=motion.force,
                span=breakaway,
                magnitude=False,
            ),
            param(
                role="STIC_SPEED",
                name=f"gap_seal_stribeck_{motion.speed_tag}",
                unit=motion.speed,
                span=stribeck_speed,
                magnitude=False,
            ),
            param(
                role="V_REG",
                name=f"gap_seal_v_reg_{motion.speed_tag}",
                unit=motion.speed,
                span=regularisation,
                fitted=False,
            ),
        ),
    )
