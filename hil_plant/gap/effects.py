"""The gap library's candidate unmodelled effects: their ids, what each one is, and its fit parameters.

The effects are those of the registry ``hil_plant.effects`` (shipped, and registered by other
packages through the entry-point group ``hil_plant.effects``): :data:`EFFECT_IDS`, the
descriptions and the readings effects are derived from it, never written out (extend the registry,
never rename an id: reports and benchmarks refer to them). Which parameters of a rig's augmented
plant an effect moves, with their null values, probe magnitudes and bounds, is declared once where
the rig attaches it (``hil_plant.rigs.<rig>.effects``). Two effects act on the readings rather than
the plant (``sensor_delay``, ``sensor_bias_gain``) and are applied after the simulation, so fitting
them costs no simulation at all; their parameters are declared per compared signal by their modules.

A parameter of an effect is a :class:`FitParam`. ``magnitude`` parameters set how strong the effect
is (null value: absent); shape parameters (a Stribeck speed, a yield travel) only shape it.
``tolerance`` is the change from null that ordinary parameter spread already explains (a leakage a
few percent off its datasheet value is not a missing effect); an effect whose magnitudes all stay
inside it is reported as within tolerance and never as the cause of a gap.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from hil_plant.effects import effect_entries, effect_ids, effect_module, get_effect
from hil_plant.errors import ConfigError
from hil_plant.models.compose import EffectParam

__all__ = [
    "DESCRIPTIONS",
    "EFFECT_IDS",
    "OUTPUT_EFFECTS",
    "FitParam",
    "PlantEffect",
    "describe",
    "fit_param",
    "output_effect",
]

#: Every effect's id: hil_plant's own in the registry's order (which the ranking keeps), then those
#: other packages register.
EFFECT_IDS: tuple[str, ...] = effect_ids()

if TYPE_CHECKING:
    #: effect id -> one line on what it is (derived on first use: it imports every effect's module)
    DESCRIPTIONS: dict[str, str]
    #: the effects acting on the recorded readings, applied after the plant simulation
    OUTPUT_EFFECTS: frozenset[str]

_derived: dict[str, Any] = {}


def __getattr__(name: str) -> Any:
    """``DESCRIPTIONS`` and ``OUTPUT_EFFECTS``, derived from the registry on first use."""
    if name == "DESCRIPTIONS":
        if name not in _derived:
            _derived[name] = {effect_id: describe(effect_id) for effect_id in EFFECT_IDS}
        return _derived[name]
    if name == "OUTPUT_EFFECTS":
        return _output_effects()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _output_effects() -> frozenset[str]:
    if "OUTPUT_EFFECTS" not in _derived:
        entries, _ = effect_entries()
        # the diagnosis's own code applies the readings effects (``hil_plant.gap.evaluate``):
        # hil_plant's only
        shipped = [e.name for e in entries if e.origin == "hil_plant"]
        _derived["OUTPUT_EFFECTS"] = frozenset(i for i in shipped if get_effect(i).acts_on == "readings")
    found: frozenset[str] = _derived["OUTPUT_EFFECTS"]
    return found


@dataclass(frozen=True)
class FitParam:
    """One fitted parameter of an effect or of the nominal model."""

    name: str  # field of the augmented parameters, or ``<kind>:<signal>`` for output effects
    unit: str
    null: float  # the value without the effect (the nominal value for nominal parameters)
    low: float
    high: float
    probes: tuple[float, ...] = ()  # values the screen simulates (magnitudes; shapes it must span)
    start: float | None = None  # where a shape parameter starts when the effect is switched on
    log: bool = False  # fitted in log space (a positive value spanning decades)
    magnitude: bool = True
    tolerance: float = 0.0  # |value - null| that ordinary parameter spread explains
    only_with: str | None = None  # a shape of one alternative form alone: that form's magnitude

    def initial(self) -> float:
        if self.start is not None:
            return self.start
        return self.probes[0] if self.probes else self.null


@dataclass(frozen=True)
class PlantEffect:
    """An effect as one plant carries it: which parameters it moves."""

    effect_id: str
    params: tuple[FitParam, ...]
    # how the screen scores it (hil_plant.gap.screen): "grid": each probe is simulated on its own
    # (an effect non-linear in its magnitude); "linear": the probes' changes superpose (ripples:
    # a cos + b sin), one least-squares solve; "calibration": each transducer's gain and offset
    # alone, as columns of the readings; "delay": a grid of delays per signal, no simulation
    screen: str = "grid"
    fixed: dict[str, float] = field(default_factory=dict)  # parameters set whenever it is on
    # the magnitudes are alternative mechanisms (a loading valve's cracking offset, or its poppet's
    # progressive opening): each is fitted on its own with the shapes, and held-out data picks one;
    # fitted together they trade off on the fit data and the pair overfits
    alternatives: bool = False

    @property
    def is_output(self) -> bool:
        return self.effect_id in _output_effects()

    def shapes_of(self, magnitude: str) -> tuple[FitParam, ...]:
        """The shape parameters of the form whose magnitude is ``magnitude``."""
        return tuple(p for p in self.params if not p.magnitude and p.only_with in (None, magnitude))


def fit_param(param: EffectParam) -> FitParam:
    """The diagnosis's view of an effect parameter's declaration: its fit range is the declared
    one, the physical range where it declares none."""
    return FitParam(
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


def output_effect(
    effect_id: str, signals: Sequence[str], spans: Mapping[str, float], dt_s: float
) -> PlantEffect:
    """The parameters of a readings effect for the compared signals, as its module declares them
    (``parameters(signal, unit=, span=, dt_s=)`` and ``SCREEN``: ``hil_plant.effects.sensor_delay``,
    ``hil_plant.effects.sensor_bias_gain``); ``spans`` holds each signal's measured range."""
    from hil_plant.gap.data import canonical_signal

    if effect_id not in _output_effects():
        raise KeyError(f"{effect_id!r} is not a readings effect")
    module = effect_module(effect_id)
    params = tuple(
        fit_param(declared)
        for s in signals
        for declared in module.parameters(s, unit=canonical_signal(s).unit, span=spans[s], dt_s=dt_s)
    )
    return PlantEffect(effect_id, params, screen=module.SCREEN)


def describe(effect_id: str) -> str:
    """One line on what an effect is (the report's legend); the id itself for one not found."""
    try:
        return get_effect(effect_id).description
    except ConfigError:
        return effect_id
