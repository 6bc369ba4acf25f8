"""``valve_dead_band``: how a valve's opening follows its spool, other than the critically lapped
linear edge: the ports stay shut until the spool passes its lap (Dasgupta 2006 sec. 5.3.5), or the
port area grows with the spool's travel in a law of its own. Two forms the diagnosis fits apart
(held-out data picks one)::

    lap:          x_eff = x - x_db (1 + s)   for x >  x_db (1 + s)
                  x_eff = x + x_db (1 - s)   for x < -x_db (1 - s),   0 between
    opening law:  x_eff = sign(x) x_full (|x| / x_full)^gamma        linear below 0.02 x_full

x_db = DB_WIDTH (the lap's mean half-width, in the spool's unit), s = DB_SKEW (its asymmetry: the
positive side's lap x_db (1 + s), the negative side's x_db (1 - s); a shape of the lap alone),
gamma = DB_EXPONENT (the opening law's exponent), x_full = VALVE_FULL (the spool's full opening:
the hst's rated current, which its site binds; the cylinder's full travel 1, a constant of the
form). ``hil_plant.models.valve.lap`` and ``opening_law``. Null: x_db = 0, s = 0, gamma = 1.

How a real valve's opening differs from the critically lapped linear edge, and what covers it:

- an overlapped spool (a lap, symmetric): x_db, the paper's dead band.
- a lap ground unequally on the two lands, or a spool whose null sits off the bushing's centre:
  the lap's skew s (in [-1, 1]; s = +-1 is a lap on one side only). A lap of x_db (1 + s) and
  x_db (1 - s) is the same as a symmetric lap x_db centred at s x_db, so s also covers a null
  shift inside a lap.
- a port area that is not linear in the travel (a notched or progressive spool, gamma > 1; a
  degressive one, or a two-stage valve whose flow gain falls towards full opening, gamma < 1): the
  opening law's gamma, bounded to 0.5 .. 2.5 (fitted within 0.6 .. 2). It scales the opening, not
  the command, so it acts on both the supply and the return edge of the bridge alike.
- left out: an underlapped or worn edge (flow through null): it is the null leakage across the
  lands, which ``leakage_change`` carries on the cylinder, and on the hst it is the cross-port
  leak the motor's own leakage takes; a soft corner to the lap: on a 12-16 s log it is told from
  the hard corner only on commands dwelling within the lap, and the opening law with gamma > 1
  (a gain that rises from small at null) is the same shape from the other side.
- left out: a monotone map of several knots: the exponent is the one shape a 12-16 s log of steps
  and sweeps determines beside the valve's own flow coefficient (which the nominal re-fit moves:
  a map's mean slope is that coefficient), and knots fitted against it trade off.
- left out: a different law on the two edges of one land, or per direction: the bridge's four
  edges are ground together; a spool whose gain differs per direction shows as the lap's skew
  near null and as a flow coefficient per direction far from it, which the re-fit's one
  coefficient and the pressures' asymmetry cannot tell apart.
- not dynamic, not pressure- or temperature-dependent: a lap is geometry; the spool's own dynamics
  are ``valve_dynamics``, and the flow forces that bend a flow gain with pressure are in the
  orifice law the rig already has.
"""

from __future__ import annotations

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import Attachment, EffectParam, Span, param
from hil_plant.models.valve import lap, opening_law

__all__ = ["EFFECT", "LAP_SKEW", "OPENING_EXPONENT", "attach", "valve_opening"]

EFFECT = Effect(
    id="valve_dead_band",
    description="valve dead band: the ports stay shut until the spool passes its lap",
    roles=("DB_WIDTH", "DB_SKEW", "DB_EXPONENT", "VALVE_FULL"),
)

DB_WIDTH = 0  # bound by hil_plant.models.compose
DB_SKEW = 0
DB_EXPONENT = 0
VALVE_FULL = 0


def valve_opening(opening: float, p: FloatArray) -> float:
    """Form at site valve_opening."""
    if p[DB_WIDTH] > 0.0:
        opening = lap(opening, p[DB_WIDTH] * (1.0 + p[DB_SKEW]), p[DB_WIDTH] * (1.0 - p[DB_SKEW]))
    if p[DB_EXPONENT] != 1.0:
        opening = opening_law(opening, p[VALVE_FULL], p[DB_EXPONENT])
    return opening


#: The lap's skew, the same on every valve: from a lap on the negative side only (-1) to one on the
#: positive side only (+1); started symmetric, where the screen probed it.
LAP_SKEW = Span(null=0.0, low=-1.0, high=1.0, fit=(-0.9, 0.9), start=0.0)

#: The opening law's exponent, the same on every valve: a progressive spool's port area grows up to
#: about as the square of its travel, a degressive one's about as its square root; 5 % of the
#: exponent is a few per cent of the flow gain at mid opening, which the flow coefficient's
#: datasheet spread explains.
OPENING_EXPONENT = Span(
    null=1.0, low=0.5, high=2.5, fit=(0.6, 2.0), probes=(0.7, 1.5), log=True, tolerance=0.05
)


def attach(*, width: Span, unit: str, suffix: str, full_opening: Span | None = None) -> Attachment:
    """The lap and the opening law at a rig's site valve_opening, fitted apart: the lap's half-width
    ``width`` in the spool's ``unit`` (the field ``gap_dead_band_<suffix>``) with its skew (a
    shape, ``gap_dead_band_skew``), and the opening law's exponent (``gap_opening_exponent``). The
    law reads the spool's full opening: the rig's own where its site binds VALVE_FULL, else a
    constant of the form (``full_opening``, the field ``gap_valve_full_<suffix>``)."""
    lap_width = param(role="DB_WIDTH", name=f"gap_dead_band_{suffix}", unit=unit, span=width)
    params: tuple[EffectParam, ...] = (
        lap_width,
        param(
            role="DB_SKEW",
            name="gap_dead_band_skew",
            unit="1",
            span=LAP_SKEW,
            magnitude=False,
            only_with=lap_width.name,
        ),
        param(role="DB_EXPONENT", name="gap_opening_exponent", unit="1", span=OPENING_EXPONENT),
    )
    if full_opening is not None:
        full = param(
            role="VALVE_FULL", name=f"gap_valve_full_{suffix}", unit=unit, span=full_opening, fitted=False
        )
        params = (*params, full)
    return EFFECT.attachment(forms={"valve_opening": valve_opening}, params=params, alternatives=True)
