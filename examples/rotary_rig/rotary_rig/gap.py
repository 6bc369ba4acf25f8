"""What the gap diagnosis may blame on the rotary rig beyond its nominal drift: the library that
``Rig.diagnosis.library`` names (``rotary_rig.gap:library``)."""

from __future__ import annotations

from hil_plant.gap.effects import FitParam, PlantEffect
from hil_plant.gap.plants import GapPlant
from hil_plant.models.base import FloatArray, ModelParams
from hil_plant.rigs.spec import DiagnosisSpec, Rig


def _same(params: ModelParams) -> ModelParams:
    # the rig's parameters already carry the effect's (gap_spool_lag_ratio, null 1)
    return params


def _no_hidden_state(x: FloatArray, p: FloatArray) -> None:
    """Every state of the rig follows from the logged signals at a window's start: nothing to set."""


def library(rig: Rig, spec: DiagnosisSpec) -> GapPlant:
    """The rotary rig's gap plant: one effect of its own (a valve slower or faster than its class);
    the diagnosis adds the sensor effects (delay, bias and gain) to every rig."""
    lag = FitParam("gap_spool_lag_ratio", "1", 1.0, 0.05, 20.0, probes=(0.5, 2.0), log=True, tolerance=0.1)
    effects = {"valve_dynamics": PlantEffect("valve_dynamics", (lag,))}
    return GapPlant(
        name=rig.name,
        model=rig.model,
        make_params=_same,
        required_inputs=spec.required_inputs,
        nominal=spec.nominal,
        effects=effects,
        regimes=spec.regimes,
        prepare_state=_no_hidden_state,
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
