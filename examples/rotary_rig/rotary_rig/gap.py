"""What the gap diagnosis may blame on the rotary rig beyond its nominal drift: the set-up that
``Rig.diagnosis.library`` names (``rotary_rig.gap:library``)."""

from __future__ import annotations

from hil_plant.gap.plants import GapPlant, library_plant
from hil_plant.rigs.spec import DiagnosisSpec, Rig
from rotary_rig.effects import library as composed_library


def library(rig: Rig, spec: DiagnosisSpec) -> GapPlant:
    """The rotary rig's gap plant: the rig with the effects of ``rotary_rig.effects`` attached (a
    valve slower or faster than its class); the diagnosis adds the sensor effects (delay, bias and
    gain) to every rig, and lists the library's other effects as not applicable."""
    return library_plant(
        rig,
        spec,
        composed_library(),
        # why some of those it does not attach cannot apply (the others: not attached)
        not_applicable_reasons={
            "friction_stiction": "no stiction form attached: its Coulomb level is re-fitted as drift",
            "load_valve_nonlinear": "the rig has no loading valve",
            "piston_ripple": "a vane actuator, no pistons",
            "load_friction": "the spring's hub has no friction of its own",
        },
        warmup_s=0.2,
        # a small rig and short logs: a few seconds of windows are plenty
        fit_budget_s=2.0,
        screen_budget_s=1.0,
    )
