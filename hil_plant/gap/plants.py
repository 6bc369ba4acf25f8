"""What the gap diagnosis needs of a rig: its model with the effects attached, the drift parameters,
the effects' fit parameters, the regimes.

For every rig that declares a diagnosis (``Rig.diagnosis``; imported lazily by ``gap_plant``):

- the model that carries the effects as parameters: the rig composed with every effect it carries
  (``hil_plant.rigs.<rig>.effects``), and how to build its parameters from the config's;
- the nominal parameters that drift in service and are re-fitted before any effect is blamed
  (valve flow gain, friction levels; ``DiagnosisSpec.nominal``): a gap those explain is not a
  missing effect;
- the effects it carries (``hil_plant.gap.effects.PlantEffect``), their fit parameters taken from
  the one declaration of each effect parameter (``hil_plant.models.compose.EffectParam``);
- how to tag operating regimes from the measured signals (``DiagnosisSpec.regimes``).
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from hil_plant.gap.effects import EFFECT_IDS, FitParam, PlantEffect
from hil_plant.models.base import FloatArray, ModelParams, PlantModel
from hil_plant.models.compose import Attachment, ComposedModel
from hil_plant.rigs import get_rig
from hil_plant.rigs.spec import DiagnosisSpec, NominalParam, RegimeSpec, Rig

__all__ = ["GapPlant", "NominalParam", "RegimeSpec", "gap_plant", "plant_effects"]


def _balances_nothing(x: FloatArray, u: FloatArray, p: FloatArray) -> None:
    """``GapPlant.balance_start`` of a plant whose effects hold no force at a run's start."""


@dataclass(frozen=True)
class GapPlant:
    """What the diagnosis needs of one plant (module docstring)."""

    name: str
    model: PlantModel
    make_params: Callable[[ModelParams], ModelParams]
    required_inputs: tuple[str, ...]
    nominal: tuple[NominalParam, ...]
    effects: dict[str, PlantEffect]
    regimes: RegimeSpec
    prepare_state: Callable[[FloatArray, FloatArray], None]
    # (x, u, p): the states that hold a force at a run's first sample (``compose.Balance``); a rig
    # whose effects hold none leaves it out
    balance_start: Callable[[FloatArray, FloatArray, FloatArray], None] = _balances_nothing
    substeps: int = 1  # sub-steps of the fits (the config's count is for real time, not needed here)
    # the longest solver step of the fits: a log sampled slower is integrated in as many sub-steps
    # per sample as keep each within it, its inputs the means of the samples either side of each
    # interval (``hil_plant.gap.evaluate``). A 1 kHz log's one step is what the fits are checked
    # at; in one 2 ms step per sample a clean cylinder logged at 500 Hz was `explained` (two
    # effects named), and in one 5 ms step at 200 Hz its fits diverged
    fit_step_s: float = 1.0e-3
    warmup_s: float = 0.4  # a fit window starts this long before its first compared sample
    # seconds of fit windows (the cost of a fit scales with it). Every fit moves all the drift
    # parameters (seven for the hst plant) with the effect's: on 4 s of windows the hst re-fit traded
    # them against a weak missing effect (a loading valve's low-pressure law taken up by the pump's
    # displacement, +5 %, and the viscous friction, -29 %, which then missed on held-out data by
    # 2.5 times the true parameters' gap); 8 s kept them within 2 % of the truth
    fit_budget_s: float = 8.0
    screen_budget_s: float = 3.0
    # readings never compared: an integral of speed (angle) drifts with any speed error
    not_compared: tuple[str, ...] = ()
    # effects of the library this plant cannot carry, with the reason (the report lists them)
    not_applicable: dict[str, str] = dataclasses.field(default_factory=dict)
    # (switch, reading): a 0/1 parameter turned on whenever every run logs that reading (the
    # piston ripple phased by the logged shaft angle rather than by the model's drifting one)
    reading_switches: tuple[tuple[str, str], ...] = ()
    # (state, reading): the states a run's first samples measure, solved through the model's
    # readings. A run starts where its readings say (at the drive enable, mid-motion, settled), the
    # other states at their equilibrium with those held (``hil_plant.gap.evaluate.Evaluator``);
    # (state, leader, factor): states that start at factor times a measured one
    start_readings: tuple[tuple[str, str], ...] = ()
    start_followers: tuple[tuple[str, str, float], ...] = ()

    def nominal_params(self, params: ModelParams) -> tuple[FitParam, ...]:
        """The nominal drift parameters as fit parameters around the config's values."""
        found = []
        for item in self.nominal:
            value = float(getattr(params, item.name))
            if item.abs_low is not None and item.abs_high is not None:
                found.append(
                    FitParam(item.name, item.unit, value, item.abs_low, item.abs_high, magnitude=False)
                )
                continue
            low, high = sorted((value * item.rel_low, value * item.rel_high))
            found.append(FitParam(item.name, item.unit, value, low, high, log=value > 0.0, magnitude=False))
        return tuple(found)


def _augment(params_type: type[ModelParams]) -> Callable[[ModelParams], ModelParams]:
    def make(params: ModelParams) -> ModelParams:
        if isinstance(params, params_type):
            return params
        return params_type(**dataclasses.asdict(params))

    return make


def plant_effects(attachments: Sequence[Attachment]) -> dict[str, PlantEffect]:
    """The gap library's view of a rig's attached effects: their fitted parameters, in the
    library's order (``hil_plant.gap.effects.EFFECT_IDS``)."""
    found = {}
    for attachment in sorted(attachments, key=lambda a: EFFECT_IDS.index(a.effect_id)):
        params = tuple(
            FitParam(
                param.name,
                param.unit,
                param.null,
                param.low if param.fit_low is None else param.fit_low,
                param.high if param.fit_high is None else param.fit_high,
                probes=param.probes,
                start=param.start,
                log=param.log,
                magnitude=param.magnitude,
                tolerance=param.tolerance,
                only_with=param.only_with,
            )
            for param in attachment.params
            if param.fitted
        )
        found[attachment.effect_id] = PlantEffect(
            attachment.effect_id, params, screen=attachment.screen, alternatives=attachment.alternatives
        )
    return found


def library_plant(
    rig: Rig,
    spec: DiagnosisSpec,
    composed: ComposedModel,
    effects: dict[str, PlantEffect] | None = None,
    **specific: Any,
) -> GapPlant:
    """The gap plant of a rig composed with its effect library (``composed``, a rig's ``library()``):
    what every rig shares, with the rig's ``specific`` fields (start readings, budgets, ...) and its
    ``effects`` where it adapts them (the effects of its attachments otherwise)."""
    return GapPlant(
        name=rig.name,
        model=composed.model,
        make_params=_augment(composed.model.params_type),
        required_inputs=spec.required_inputs,
        nominal=spec.nominal,
        effects=plant_effects(composed.attachments) if effects is None else effects,
        regimes=spec.regimes,
        prepare_state=composed.prepare_state,
        balance_start=composed.balance_start,
        **specific,
    )


def hst_library(rig: Rig, spec: DiagnosisSpec) -> GapPlant:
    """The hst rig with every effect of ``hil_plant.rigs.hst.effects`` attached."""
    from hil_plant.rigs.hst.effects import library

    return library_plant(
        rig,
        spec,
        library(),
        not_compared=("angle_rad",),
        # the ripple is locked to the real shaft: the model's angle drifts from it by the integral
        # of any speed error (1 % of 25 rad/s is 4 rad over a 16 s run, many periods of an
        # 18-per-revolution line), so a phase fitted on one run would not hold on another
        reading_switches=(("gap_ripple_angle_ref", "angle_rad"),),
        start_readings=(
            ("Pmi_Pa", "p_motor_in_bar"),
            ("Pmo_Pa", "p_motor_out_bar"),
            ("Ppp_Pa", "p_pump_bar"),
            ("omega_rad_s", "speed_rad_s"),
            ("angle_rad", "angle_rad"),
        ),
        # the lines' valve-side pressures and flows are left to the start's equilibrium with the
        # measured port pressures: held level with the ports, a line carries no flow (its drop
        # R q is zero), and a motor turning at the first sample then starts with its lines empty
        # of flow, a pressure spike of a hundred bar in the first milliseconds of every run
    )


def press_library(rig: Rig, spec: DiagnosisSpec) -> GapPlant:
    """The press with every effect of ``hil_plant.rigs.mts_press.effects`` attached.

    A force beyond the linear load slows the loop only through the velocity stiffness b_h, which
    the 0 A calibration cannot pin down: the two force effects fit it with their own parameters.
    """
    from hil_plant.rigs.mts_press.effects import library

    composed = library()
    coupling = FitParam(
        "velocity_stiffness_Ns_m", "N s/m", 1.0e6, 1.0e3, 1.0e10, start=1.0e7, log=True, magnitude=False
    )
    effects = plant_effects(composed.attachments)
    for effect_id in ("load_friction", "friction_stiction"):
        effects[effect_id] = dataclasses.replace(
            effects[effect_id], params=(*effects[effect_id].params, coupling)
        )
    return library_plant(
        rig,
        spec,
        composed,
        effects,
        warmup_s=0.3,
        # no state from the first samples: the press holds its position in closed loop, and a
        # displacement transducer's offset cannot be told from a position there; started at the
        # loop's equilibrium (the measured one moved the MR damper's held-out force gap from 6.7 %
        # to 8.7 %)
        start_readings=(),
        fit_budget_s=10.0,
        screen_budget_s=6.0,
        not_applicable={
            "valve_dead_band": "the press's controller and valve are not modelled apart",
            "load_valve_nonlinear": "the press has no loading valve",
            "piston_ripple": "no hydrostatic unit",
            "bulk_modulus": "the closed loop hides the oil column; its stiffness is in the loop lag",
            "line_dynamics": "the closed loop hides the lines; their lag is in the loop lag",
            "supply_pressure_droop": "no supply model in the closed-loop actuator",
            "leakage_change": "no leakage path in the closed-loop actuator",
            "drive_current_noise": "the valve drive is inside the MTS controller",
        },
    )


def cylinder_library(rig: Rig, spec: DiagnosisSpec) -> GapPlant:
    """The cylinder rig with every effect of ``hil_plant.rigs.cylinder.effects`` attached."""
    from hil_plant.rigs.cylinder.effects import library

    return library_plant(
        rig,
        spec,
        library(),
        not_applicable={
            "line_dynamics": "the rig's lines are lumped into the chamber volumes V01, V02 (as in the paper)",
            "piston_ripple": "the pump is a constant-flow source, the actuator a cylinder",
            "load_valve_nonlinear": "the cylinder rig has no loading valve",
        },
        start_readings=(
            ("p1_Pa", "p_a_bar"),
            ("p2_Pa", "p_b_bar"),
            ("ps_Pa", "p_supply_bar"),
            ("velocity_m_s", "velocity_mm_s"),
            ("position_m", "position_mm"),
        ),
        # the built-in PID's position filter starts at the measured position (in mm), as the rig's
        # own initial guess starts it at the configured one
        start_followers=(("pid_filter_mm", "position_m", 1000.0),),
    )


_cache: dict[str, GapPlant] = {}


def gap_plant(name: str) -> GapPlant:
    """The gap description of rig ``name`` (its ``Rig.diagnosis``); KeyError when the rig has none."""
    if name in _cache:
        return _cache[name]
    rig = get_rig(name)
    spec = rig.diagnosis
    if spec is None:
        raise KeyError(f"rig {name!r} declares no gap diagnosis (Rig.diagnosis)")
    module_name, _, attribute = spec.library.partition(":")
    library: Callable[[Rig, DiagnosisSpec], GapPlant] = getattr(
        importlib.import_module(module_name), attribute
    )
    _cache[name] = library(rig, spec)
    return _cache[name]
