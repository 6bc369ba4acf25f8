"""The effects the mts_press rig carries: each attached at its sites by its module's factory.

As for the hst and cylinder rigs (``hil_plant.rigs.hst.effects``): this rig gives each effect's
factory (``hil_plant.effects.<id>``) its states, units and a ``Span`` per parameter. The press's
load is an MR damper: its yield force reaches kilonewtons, so the probes are hundreds of newtons.
Its Bouc-Wen shape (n, beta) is fitted, unlike on the paper rigs: an MR damper's hysteresis loop is
what the diagnosis must match, and its shape varies with the coil current.
"""

from __future__ import annotations

from hil_plant.effects import friction_stiction, load_friction, valve_dynamics
from hil_plant.effects.spec import LINEAR
from hil_plant.models.compose import Attachment, EffectLibrary, Span
from hil_plant.rigs.mts_press.equations import TEMPLATE

__all__ = ["ATTACHMENTS", "attach", "library"]

ATTACHMENTS: tuple[Attachment, ...] = (
    load_friction.attach(
        motion=LINEAR,
        speed_state="velocity_m_s",
        yield_level=Span(null=0.0, low=0.0, high=1e6, fit=(0.0, 1e5), probes=(300.0, 1000.0), tolerance=20.0),
        travel=Span(null=2.0e-4, low=1e-7, high=1.0, fit=(1e-6, 5e-3), start=2e-4, log=True),
        sliding_speed=1.0e-3,
        # the Bouc-Wen shape: n sets how sharply the force yields, beta how stiffly it unloads
        shape=Span(null=2.0, low=0.5, high=5.0, start=2.0, log=True),
        beta=Span(null=0.5, low=0.0, high=1.0, fit=(0.01, 1.0), start=0.5),
    ),
    # the press has no friction law of its own: the form is the seals' whole friction
    friction_stiction.attach_seal(
        motion=LINEAR,
        coulomb=Span(null=0.0, low=0.0, high=1e6, fit=(0.0, 1e5), probes=(300.0, 1000.0), tolerance=20.0),
        breakaway=Span(null=0.0, low=0.0, high=1e6, fit=(0.0, 1e5), start=100.0),
        stribeck_speed=Span(null=5.0e-3, low=1e-6, high=10.0, fit=(1e-5, 0.5), start=5e-3, log=True),
        regularisation=Span(null=1.0e-3, low=1e-7, high=1.0),
    ),
    valve_dynamics.attach_first_order(lag=valve_dynamics.lag_ratio(), lag_field="gap_lag_ratio"),
)

_LIBRARY = EffectLibrary("mts_press", TEMPLATE, ATTACHMENTS)
#: the press with every effect attached (the diagnosis's model), and with some of them
library = _LIBRARY.library
attach = _LIBRARY.attach
