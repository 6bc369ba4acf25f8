"""What the gap diagnosis may blame on the rotary rig beyond its nominal drift: the library that
``Rig.diagnosis.library`` names (``rotary_rig.gap:library``)."""

from __future__ import annotations

import dataclasses

from hil_plant.gap.plants import GapPlant, plant_effects
from hil_plant.models.base import ModelParams
from hil_plant.rigs.spec import DiagnosisSpec, Rig
from rotary_rig.effects import library as composed_library


def library(rig: Rig, spec: DiagnosisSpec) -> GapPlant:
    """The rotary rig's gap plant: the rig with the effects of ``rotary_rig.effects`` attached (a
    valve slower or faster than its class); the diagnosis adds the sensor effects (delay, bias and
    gain) to every rig."""
    composed = composed_library()
    params_type = composed.model.params_type

    def make_params(params: ModelParams) -> ModelParams:
        # the config's parameters with the effects' at their null values
        return params if isinstance(params, params_type) else params_type(**dataclasses.asdict(params))

    return GapPlant(
        name=rig.name,
        model=composed.model,
        make_params=make_params,
        required_inputs=spec.required_inputs,
        nominal=spec.nominal,
        effects=plant_effects(composed.attachments),
        regimes=spec.regimes,
        # every state follows from the logged signals at a window's start: nothing to set
        prepare_state=composed.prepare_state,
        balance_start=composed.balance_start,
        warmup_s=0.2,
        # a small rig and short logs: a few seconds of windows are plenty
        fit_budget_s=2.0,
        screen_budget_s=1.0,
        not_applicable={
            "valve_dead_band": "not carried by this example rig",
            "friction_stiction": "not carried by this example rig (its Coulomb level is re-fitted as drift)",
            "load_valve_nonlinear": "the rig has no loading valve",
            "piston_ripple": "a vane actuator, no pistons",
            "bulk_modulus": "not carried by this example rig",
            "line_dynamics": "not carried by this example rig",
            "supply_pressure_droop": "not carried by this example rig",
            "leakage_change": "not carried by this example rig",
            "drive_current_noise": "not carried by this example rig",
            "load_friction": "the spring's hub has no friction of its own",
        },
    )
