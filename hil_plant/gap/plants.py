"""What the gap diagnosis needs of a rig: its model with the effects attached, the drift parameters,
the effects' fit parameters, the regimes.

For every rig that declares a diagnosis (``Rig.diagnosis``), ``gap_plant(name)`` imports the rig's
own set-up (``DiagnosisSpec.library``, ``hil_plant.rigs.<rig>.gap:library`` for the shipped rigs,
``rotary_rig.gap:library`` for the example), which builds its :class:`GapPlant` with
:func:`library_plant` from:

- the model that carries the effects as parameters: the rig composed with every effect it carries
  (``hil_plant.rigs.<rig>.effects.library()``), and how to build its parameters from the config's;
- the nominal parameters that drift in service and are re-fitted before any effect is blamed
  (valve flow gain, friction levels; ``DiagnosisSpec.nominal``): a gap those explain is not a
  missing effect;
- the effects it carries (``hil_plant.gap.effects.PlantEffect``), their fit parameters taken from
  the one declaration of each effect parameter (``hil_plant.models.compose.EffectParam``);
- the effects of the library it does not carry (``GapPlant.not_applicable``, derived: the report
  lists them, with the reason the rig gives where it gives one);
- how to tag operating regimes from the measured signals (``DiagnosisSpec.regimes``);
- what only that rig knows: which states its logs measure at a run's start, which inputs of its
  model are fed from its logs (``GapPlant.reference_inputs``), its fit budgets.

Nothing here names a rig or its signals: each fact about one rig lives in that rig's package.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from hil_plant.effects import get_effect
from hil_plant.errors import ConfigError
from hil_plant.gap.effects import EFFECT_IDS, OUTPUT_EFFECTS, FitParam, PlantEffect, fit_param
from hil_plant.models.base import FloatArray, ModelParams, PlantModel
from hil_plant.models.compose import Attachment, ComposedModel
from hil_plant.rigs import get_rig
from hil_plant.rigs.spec import DiagnosisSpec, NominalParam, RegimeSpec, Rig

__all__ = [
    "NOT_ATTACHED",
    "RUN_TIME",
    "GapPlant",
    "NominalParam",
    "RegimeSpec",
    "gap_plant",
    "library_plant",
    "not_applicable",
    "plant_effects",
]

#: The source of a ``GapPlant.reference_inputs`` entry that is the log's time since its first sample
#: rather than one of its readings.
RUN_TIME = "time_s"
#: The reason ``not_applicable`` gives for an effect of the library a rig does not attach and says
#: nothing about.
NOT_ATTACHED = "not attached to this rig"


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
    # interval (``hil_plant.gap.evaluate``). The fits are checked at a 1 kHz log's one step; a
    # step as long as a slow log's sample adds an integration error that the diagnosis would take
    # for a missing effect, or makes the fits diverge
    fit_step_s: float = 1.0e-3
    warmup_s: float = 0.4  # a fit window starts this long before its first compared sample
    # seconds of fit windows (the cost of a fit scales with it). Every fit moves all the drift
    # parameters with the effect's: on too few seconds they trade off against a weak missing
    # effect, and a re-fit that absorbed part of it misses on held-out data
    fit_budget_s: float = 8.0
    screen_budget_s: float = 3.0
    # readings never compared: an integral of speed (angle) drifts with any speed error
    not_compared: tuple[str, ...] = ()
    # the effects of the library (``hil_plant.gap.effects.EFFECT_IDS``, less the output effects the
    # diagnosis adds to every rig) this plant does not carry, with the reason (the report lists
    # them): derived by ``library_plant`` from what the rig attaches (``not_applicable``)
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
    # (input, source): inputs of the model that a run's log feeds although it does not log them as
    # inputs (an effect's reference signal: the logged shaft angle a ripple is phased by), each
    # from a reading of the same run or from its time since its first sample (``RUN_TIME``); at
    # the input's default where the run does not log the reading
    reference_inputs: tuple[tuple[str, str], ...] = ()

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
    """``GapPlant.make_params`` of a composed model: the config's parameters, with the effects' at
    their null values."""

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
        if not attachment.candidate:
            continue  # a rig element (Attachment.candidate): part of the model, not a suspect
        params = tuple(fit_param(param) for param in attachment.params if param.fitted)
        found[attachment.effect_id] = PlantEffect(
            attachment.effect_id, params, screen=attachment.screen, alternatives=attachment.alternatives
        )
    return found


def not_applicable(rig: str, attached: Sequence[str], reasons: Mapping[str, str]) -> dict[str, str]:
    """The effects of the library that rig ``rig`` does not carry, each with its reason.

    The library's plant effects are ``hil_plant.gap.effects.EFFECT_IDS`` less the output effects
    (``OUTPUT_EFFECTS``, which the diagnosis adds to every rig). ``reasons`` gives, for some of those
    the rig does not attach, why it cannot carry them ("the press has no loading valve"); first
    those, in the rig's order, then every other effect it does not attach, in the library's order,
    with ``NOT_ATTACHED``. A reason for an effect the rig attaches, or for one the library does not
    have, is a ConfigError.
    """
    # rig elements (``Effect.suspect`` False) are no missing effect a rig could lack
    plant_ids = [e for e in EFFECT_IDS if e not in OUTPUT_EFFECTS and get_effect(e).suspect]
    where = f"rig {rig}: diagnosis"
    for effect_id in reasons:
        if effect_id not in plant_ids:
            raise ConfigError(
                where, f"a reason is given for {effect_id!r}, which is not a plant effect of the library"
            )
        if effect_id in attached:
            raise ConfigError(
                where, f"a reason is given why {effect_id!r} does not apply, but it attaches it"
            )
    found = dict(reasons)
    for effect_id in plant_ids:
        if effect_id not in attached and effect_id not in found:
            found[effect_id] = NOT_ATTACHED
    return found


def _checked_reference_inputs(
    rig: str, model: PlantModel, reference_inputs: Sequence[tuple[str, str]]
) -> tuple[tuple[str, str], ...]:
    """``reference_inputs`` as given, each an input of ``model`` fed by one of its readings or by
    ``RUN_TIME``; a ConfigError names the first that is not."""
    where = f"rig {rig}: diagnosis"
    for name, source in reference_inputs:
        if name not in model.input_names:
            raise ConfigError(where, f"reference input {name!r} is not an input of its model")
        if source != RUN_TIME and source not in model.output_names:
            raise ConfigError(
                where, f"reference input {name!r} is fed from {source!r}, neither a reading nor {RUN_TIME!r}"
            )
    return tuple((name, source) for name, source in reference_inputs)


def library_plant(
    rig: Rig,
    spec: DiagnosisSpec,
    composed: ComposedModel,
    *,
    not_applicable_reasons: Mapping[str, str] | None = None,
    coupled_params: Mapping[str, Sequence[FitParam]] | None = None,
    reference_inputs: Sequence[tuple[str, str]] = (),
    **specific: Any,
) -> GapPlant:
    """The gap plant of ``rig`` composed with the effects it carries: what a rig's diagnosis set-up
    (``DiagnosisSpec.library``, called as ``library(rig, spec)``) returns.

    ``composed`` is the rig with every effect it carries attached (its effects module's
    ``library()``); the model, the parameters' constructor (the config's parameters with the
    effects' at their null values), the effects' fit parameters, the start's state preparation and
    balance come from it, the required inputs, drift parameters and regimes from ``spec``.

    What only the rig knows, by keyword:

    - ``not_applicable_reasons``: why it cannot carry some effects of the library it does not
      attach; every other one it does not attach is listed too (:func:`not_applicable`);
    - ``coupled_params``: effect id -> parameters of the rig's own (not drift parameters) that the
      effect's fit moves with the effect's, appended to its fit parameters (a force beyond the
      press's linear load acts through a loop stiffness only such a force reveals);
    - ``reference_inputs``: ``GapPlant.reference_inputs``, checked against the model;
    - ``specific``: any other field of :class:`GapPlant` (start readings, budgets, warm-up, ...).
    """
    effects = plant_effects(composed.attachments)
    for effect_id, extra in (coupled_params or {}).items():
        if effect_id not in effects:
            raise ConfigError(
                f"rig {rig.name}: diagnosis",
                f"parameters are coupled to {effect_id!r}, which it does not carry",
            )
        effect = effects[effect_id]
        effects[effect_id] = dataclasses.replace(effect, params=(*effect.params, *extra))
    return GapPlant(
        name=rig.name,
        model=composed.model,
        make_params=_augment(composed.model.params_type),
        required_inputs=spec.required_inputs,
        nominal=spec.nominal,
        effects=effects,
        regimes=spec.regimes,
        prepare_state=composed.prepare_state,
        balance_start=composed.balance_start,
        not_applicable=not_applicable(
            rig.name, [a.effect_id for a in composed.attachments], not_applicable_reasons or {}
        ),
        reference_inputs=_checked_reference_inputs(rig.name, composed.model, reference_inputs),
        **specific,
    )


_cache: dict[str, GapPlant] = {}


def gap_plant(name: str) -> GapPlant:
    """The gap description of rig ``name``: what its ``Rig.diagnosis.library`` returns, built once.
    KeyError when the rig declares no diagnosis, ConfigError when its set-up cannot be imported."""
    if name in _cache:
        return _cache[name]
    rig = get_rig(name)
    spec = rig.diagnosis
    if spec is None:
        raise KeyError(f"rig {name!r} declares no gap diagnosis (Rig.diagnosis)")
    module_name, _, attribute = spec.library.partition(":")
    try:
        library: Callable[[Rig, DiagnosisSpec], GapPlant] = getattr(
            importlib.import_module(module_name), attribute
        )
    except (ImportError, AttributeError) as err:
        raise ConfigError(
            f"rig {name}: diagnosis", f"its set-up {spec.library} cannot be loaded: {err}"
        ) from None
    _cache[name] = library(rig, spec)
    return _cache[name]
