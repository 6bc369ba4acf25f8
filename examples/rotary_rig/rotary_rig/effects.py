"""The effects the rotary rig carries, from hil_plant's library (``hil_plant.effects``): each
attached at a site of its equations, its parameters declared once here (``Rig.effects`` names this
module). Fault scripts switch them on (``kind: effect``); the gap diagnosis fits them."""

from __future__ import annotations

from hil_plant.effects import valve_dynamics
from hil_plant.models.compose import Attachment, EffectLibrary
from rotary_rig.equations import TEMPLATE

__all__ = ["ATTACHMENTS", "attach", "library"]

ATTACHMENTS: tuple[Attachment, ...] = (
    # a valve slower or faster than its class: the spool's lag times r (null 1)
    valve_dynamics.attach_first_order(lag=valve_dynamics.lag_ratio(), lag_field="gap_spool_lag_ratio"),
)

_LIBRARY = EffectLibrary("rotary", TEMPLATE, ATTACHMENTS)
library = _LIBRARY.library
attach = _LIBRARY.attach
