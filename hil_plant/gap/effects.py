"""The library of candidate unmodelled effects: ids, what each one is, and its fit parameters.

An effect is identified by its id (extend the table, never rename an id: reports and benchmarks
refer to them). Its physical form is written out in ``hil_plant.models.effects``; which parameters
of an augmented plant it moves, with their null values, probe magnitudes and bounds, is declared per
plant in ``hil_plant.gap.plants``. Two effects act on the readings rather than the plant
(``sensor_delay``, ``sensor_bias_gain``) and are applied after the simulation, so fitting them costs
no simulation at all.

A parameter of an effect is a :class:`FitParam`. ``magnitude`` parameters set how strong the effect
is (null value: absent); shape parameters (a Stribeck speed, a yield travel) only shape it.
``tolerance`` is the change from null that ordinary parameter spread already explains (a leakage a
few percent off its datasheet value is not a missing effect); an effect whose magnitudes all stay
inside it is reported as within tolerance and never as the cause of a gap.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

EFFECT_IDS: tuple[str, ...] = (
    "valve_dead_band",
    "friction_stiction",
    "load_valve_nonlinear",
    "piston_ripple",
    "bulk_modulus",
    "line_dynamics",
    "valve_dynamics",
    "sensor_delay",
    "sensor_bias_gain",
    "supply_pressure_droop",
    "leakage_change",
    "drive_current_noise",
    "load_friction",
)

DESCRIPTIONS: dict[str, str] = {
    "valve_dead_band": "valve dead band: the ports stay shut until the spool passes its lap",
    "friction_stiction": "stiction/Stribeck friction of the drive at low speed: a static map or bristles",
    "load_valve_nonlinear": "loading valve's flow law: cracking pressure, progressive poppet or orifice",
    "piston_ripple": "multi-piston flow and torque ripple of the hydrostatic unit",
    "bulk_modulus": "air in the oil or compliant hoses: a softer, pressure-dependent fluid stiffness",
    "line_dynamics": "fluid inertia in the lines between valve and actuator",
    "valve_dynamics": "spool bandwidth or damping other than the valve class assumed",
    "sensor_delay": "transport delay between the plant and the recorded reading",
    "sensor_bias_gain": "calibration offset and gain of a transducer",
    "supply_pressure_droop": "supply pressure that sags with the flow drawn (droop, line, accumulator)",
    "leakage_change": "internal and external leakage other than nominal (wear)",
    "drive_current_noise": "periodic fluctuation of the drive signal (amplifier or mains ripple)",
    "load_friction": "yield, Coulomb or hysteretic (Bouc-Wen) friction of the driven load",
}

# effects acting on the recorded readings, applied after the plant simulation
OUTPUT_EFFECTS: frozenset[str] = frozenset({"sensor_delay", "sensor_bias_gain"})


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
        return self.effect_id in OUTPUT_EFFECTS

    def shapes_of(self, magnitude: str) -> tuple[FitParam, ...]:
        """The shape parameters of the form whose magnitude is ``magnitude``."""
        return tuple(p for p in self.params if not p.magnitude and p.only_with in (None, magnitude))


def output_effect(
    effect_id: str, signals: Sequence[str], spans: Mapping[str, float], dt_s: float
) -> PlantEffect:
    """The parameters of a readings effect for the compared signals.

    ``sensor_delay``: a delay per signal, 0..50 ms; below a quarter of a sample it is no delay.
    ``sensor_bias_gain``: a gain per signal and an offset in the signal's unit, each with a
    tolerance of 1 % (of the gain; of the signal's measured range): a transducer's usual accuracy,
    within which a calibration error is ordinary spread, not a missing effect.
    """
    from hil_plant.gap.data import canonical_signal

    if effect_id == "sensor_delay":
        params = tuple(
            FitParam(f"delay:{s}", "s", 0.0, 0.0, 0.05, probes=(0.002,), tolerance=0.25 * dt_s)
            for s in signals
        )
        return PlantEffect(effect_id, params, screen="delay")
    if effect_id == "sensor_bias_gain":
        found: list[FitParam] = []
        for s in signals:
            span = spans[s]
            found.append(FitParam(f"gain:{s}", "1", 1.0, 0.5, 2.0, probes=(1.01,), tolerance=0.01))
            found.append(
                FitParam(
                    f"bias:{s}",
                    canonical_signal(s).unit,
                    0.0,
                    -span,
                    span,
                    probes=(0.01 * span,),
                    tolerance=0.01 * span,
                )
            )
        return PlantEffect(effect_id, tuple(found), screen="calibration")
    raise KeyError(f"{effect_id!r} is not a readings effect")


def describe(effect_id: str) -> str:
    """One line on what an effect is (the report's legend)."""
    return DESCRIPTIONS.get(effect_id, effect_id)
