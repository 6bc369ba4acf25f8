"""The effects the rotary rig carries, each attached at a site of its equations by its module's
factory with this rig's ranges (``Rig.effects`` names this module): ``valve_dynamics`` from
hil_plant's library (``hil_plant.effects``), and ``vane_leakage``, this package's own
(``rotary_rig.vane_leakage``, registered through the entry point ``hil_plant.effects``). Fault
scripts switch them on (``kind: effect``); the gap diagnosis fits them."""

from __future__ import annotations

from hil_plant.effects import valve_dynamics
from hil_plant.models.compose import Attachment, EffectLibrary, Span
from rotary_rig import vane_leakage
from rotary_rig.equations import TEMPLATE

__all__ = ["ATTACHMENTS", "attach", "library"]

ATTACHMENTS: tuple[Attachment, ...] = (
    # a valve slower or faster than its class: the spool's lag times r (null 1)
    valve_dynamics.attach_first_order(lag=valve_dynamics.lag_ratio(), lag_field="gap_spool_lag_ratio"),
    # the vane's clearance opening under pressure: at 1e-8 /Pa the leakage at 50 bar is 16 % above
    # the nominal law, at 5e-8 /Pa twice it; 2e-9 /Pa (3 % at 50 bar) is within the leakage's spread
    vane_leakage.attach(
        growth=Span(null=0.0, low=0.0, high=1e-6, fit=(0.0, 2e-7), probes=(1e-8, 5e-8), tolerance=2e-9)
    ),
)

_LIBRARY = EffectLibrary("rotary", TEMPLATE, ATTACHMENTS)
library = _LIBRARY.library
attach = _LIBRARY.attach
