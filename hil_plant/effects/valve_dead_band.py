"""``valve_dead_band``: the ports stay shut until the spool passes its lap (Dasgupta 2006 sec. 5.3.5).

    x_eff = sign(x) max(|x| - x_db, 0)      x_db = DB_WIDTH, the lap's half-width in the spool's unit

(``hil_plant.models.valve.dead_band``). Null: x_db = 0.
"""

from __future__ import annotations

from hil_plant.effects.spec import Effect
from hil_plant.models.base import FloatArray
from hil_plant.models.compose import Attachment, Span, param
from hil_plant.models.valve import dead_band

__all__ = ["EFFECT", "attach", "valve_opening"]

EFFECT = Effect(
    id="valve_dead_band",
    description="valve dead band: the ports stay shut until the spool passes its lap",
    roles=("DB_WIDTH",),
)

DB_WIDTH = 0  # bound by hil_plant.models.compose


def valve_opening(opening: float, p: FloatArray) -> float:
    """Form at site valve_opening."""
    if p[DB_WIDTH] > 0.0:
        return dead_band(opening, p[DB_WIDTH])
    return opening


def attach(*, width: Span, unit: str, suffix: str) -> Attachment:
    """The dead band at a rig's site valve_opening: its half-width ``width`` in the spool's
    ``unit``, the field ``gap_dead_band_<suffix>``."""
    return EFFECT.attachment(
        forms={"valve_opening": valve_opening},
        params=(param(role="DB_WIDTH", name=f"gap_dead_band_{suffix}", unit=unit, span=width),),
    )
