"""Acceptance plans (YAML): a sequence of steps, each with the criteria its response must meet.

::

    name: hst_speed                         # default: the file's stem
    description: Dasgupta 2006 situations under closed-loop speed control
    config: hst                             # plant config: 'hst', 'cylinder' or a path (from the plan)
    effects: [valve_dead_band]              # effects of the rig's library a step's faults may ramp (optional)
    signal: speed_rad_s                     # the controlled reading (default: the plant's)
    initial:                                # sent by the bench from the start
      setpoint: 50.0                        # the controller's setpoint, in the signal's unit
      load_resistance_Nsm5: 7.5e9           # load setpoints (hst: Rpl; cylinder: mass, force)
    settle_s: 1.0                           # pre-roll before the first step, not judged
    criteria:                               # plan-wide: judged over every step together
      pressure_limit_bar: {max: 99.0}
      no_rx_timeout: true
    steps:
      - name: speed step 50 -> 70 rad/s
        duration_s: 1.0
        setpoint: 70.0                      # or {step: 70}, {ramp: {to, over_s}},
                                            # {square: {low, high, period_s, [first: high|low]}},
                                            # {sine: {amplitude, period_s}} (about the setpoint
                                            # in force: a tracking test, no edges)
        load: {load_resistance_Nsm5: 6.0e10}    # optional, at the step's start
        faults: ../faults/x.yaml            # optional: a fault script file (from the plan's folder)
                                            # or inline: {faults: [...]} or a list of entries
        criteria:
          rise_time_s: 0.12                 # a number is {max: number}
          settling_time_s: {max: 0.3, band_pct: 2}

A step with no ``setpoint``, ``load`` or ``faults`` is a wait. Criteria, all upper limits (``max``):

=======================  =====================================================================
criterion                what is judged (``r`` setpoint as sent, ``y`` the signal, ``e = r - y``)
=======================  =====================================================================
rise_time_s              10 -> 90 % of a setpoint step, s; a square wave: its worst edge
overshoot_pct            beyond the new setpoint, % of the step
settling_time_s          last exit from the band ``band_pct`` (2 or 5, default 2) % of the step
                         around the setpoint, s from the step
steady_state_error       |mean e| over the last ``window_s`` (default 0.1 s) of the step (of each
                         edge), in the signal's unit
iae, ise                 integral of |e| and of e^2 over the step
max_deviation            max |e| over the step from ``after_s`` (default 0) on
peak_pressure_bar        max of ``signals`` (default: every ``*_bar`` reading) over the step
pressure_limit_bar       no frame with a pressure of ``signals`` (default: every ``*_bar``
                         reading) over the limit (plan-wide: the whole run)
recovery_time_s          after the step's load change or the end of its fault: last exit from
                         the band (``band`` in the signal's unit, or ``band_pct`` % of |r|), s
time_to_safe_state_s     from the first fault start of the step to the first frame whose plant
                         state is one of ``states`` (default [Safe]), s
no_rx_timeout            no frame with the RX-timeout flag (``true``, or ``{max: frames}``)
=======================  =====================================================================

On a step with a load change or a fault and no setpoint change, rise time, overshoot and settling
read the recovery as a step response: from the value at the load change (or at the fault's end)
to the setpoint. Every error names the plan, the key path and what is wrong:
``error: plans/x.yaml: steps[2].criteria.settling_time_s.band_pct: 7 is outside [0.1, 50]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil_plant.acceptance.session import Ramp, SetpointProgram, Sine, Square, Step
from hil_plant.yaml_io import Section, as_number, key_path, load_yaml

if TYPE_CHECKING:
    from hil_plant.config import PlantConfig

__all__ = [
    "CRITERIA",
    "CriterionDef",
    "CriterionSpec",
    "FaultSource",
    "Plan",
    "StepSpec",
    "load_plan",
    "parse_plan",
]

TOP_LEVEL_KEYS = frozenset(
    {"name", "description", "config", "effects", "signal", "initial", "settle_s", "criteria", "steps"}
)
STEP_KEYS = frozenset({"name", "description", "duration_s", "setpoint", "load", "faults", "criteria"})
PLANT_STATES = {"Init": 0, "Running": 1, "Paused": 2, "Safe": 3, "Fault": 4}
MAX_DURATION_S = 1.0e5


@dataclass(frozen=True)
class CriterionDef:
    """One kind of criterion: its unit, its options, and which steps it makes sense on."""

    unit: str
    options: frozenset[str] = frozenset()
    #: "any" (also plan-wide); "response": a setpoint step, square wave, load change or fault;
    #: "disturbance": a load change or fault; "fault": a fault script
    needs: str = "any"
    help: str = ""


CRITERIA: dict[str, CriterionDef] = {
    "rise_time_s": CriterionDef("s", needs="response", help="10 -> 90 % rise time"),
    "overshoot_pct": CriterionDef("%", needs="response", help="overshoot beyond the setpoint"),
    "settling_time_s": CriterionDef("s", frozenset({"band_pct"}), needs="response", help="settling time"),
    "steady_state_error": CriterionDef("signal", frozenset({"window_s"}), help="steady-state error"),
    "iae": CriterionDef("signal*s", help="integral of |e|"),
    "ise": CriterionDef("signal^2*s", help="integral of e^2"),
    "max_deviation": CriterionDef("signal", frozenset({"after_s"}), help="largest |e|"),
    "peak_pressure_bar": CriterionDef("bar", frozenset({"signals"}), help="peak pressure"),
    "pressure_limit_bar": CriterionDef("bar", frozenset({"signals"}), help="no pressure over the limit"),
    "recovery_time_s": CriterionDef(
        "s", frozenset({"band_pct", "band"}), needs="disturbance", help="recovery time"
    ),
    "time_to_safe_state_s": CriterionDef(
        "s", frozenset({"states"}), needs="fault", help="time to safe state"
    ),
    "no_rx_timeout": CriterionDef("frames", help="frames with the RX-timeout flag"),
}


@dataclass(frozen=True)
class CriterionSpec:
    """A criterion as the plan states it: ``value <= limit``."""

    name: str
    limit: float
    path: str
    band_pct: float = 2.0
    band: float | None = None
    window_s: float = 0.1
    after_s: float = 0.0
    signals: tuple[str, ...] = ()
    states: tuple[int, ...] = (PLANT_STATES["Safe"],)

    @property
    def definition(self) -> CriterionDef:
        return CRITERIA[self.name]

    def describe_limit(self, unit: str) -> str:
        if self.name == "no_rx_timeout":
            return "no RX timeout" if self.limit == 0 else f"<= {self.limit:g} frames with RX timeout"
        if self.name == "pressure_limit_bar":
            return f"no pressure over {self.limit:g} bar"
        extra = ""
        if self.name == "settling_time_s":
            extra = f" ({self.band_pct:g} % band)"
        elif self.name == "recovery_time_s":
            extra = (
                f" (band {self.band:g} {unit})" if self.band is not None else f" ({self.band_pct:g} % band)"
            )
        return f"<= {self.limit:g} {unit}{extra}"


@dataclass(frozen=True)
class FaultSource:
    """A fault script of a step: a file, or inline data; ``where`` names it in errors."""

    where: str
    path: Path | None = None
    data: Any = None

    def hooks(self, config: PlantConfig) -> Any:
        from hil_plant.acceptance.session import fault_hooks

        return fault_hooks(self.path if self.path is not None else self.data, config, self.where)


@dataclass(frozen=True)
class StepSpec:
    index: int
    name: str
    duration_s: float
    path: str
    setpoint: SetpointProgram | None = None
    load: dict[str, float] = field(default_factory=dict)
    faults: FaultSource | None = None
    criteria: tuple[CriterionSpec, ...] = ()
    description: str = ""

    @property
    def label(self) -> str:
        return f"steps[{self.index}]"

    def describe_actions(self) -> str:
        parts = []
        if self.setpoint is not None:
            parts.append(f"setpoint {self.setpoint.describe()}")
        if self.load:
            parts.append("load " + ", ".join(f"{k} {v:g}" for k, v in self.load.items()))
        if self.faults is not None:
            parts.append(f"faults {self.faults.path.name if self.faults.path else 'inline'}")
        return "; ".join(parts) or "wait"


@dataclass(frozen=True)
class Plan:
    path: str
    name: str
    description: str
    config: PlantConfig
    signal: str
    initial_setpoint: float
    initial_load: dict[str, float]
    settle_s: float
    steps: tuple[StepSpec, ...]
    criteria: tuple[CriterionSpec, ...]

    @property
    def plant(self) -> str:
        return self.config.rig.name

    @property
    def duration_s(self) -> float:
        return self.settle_s + sum(step.duration_s for step in self.steps)

    def criteria_count(self) -> int:
        return len(self.criteria) + sum(len(step.criteria) for step in self.steps)


# ------------------------------------------------------------------------------------------------
# parsing


def _resolve_config(text: str, plan_dir: Path) -> Path:
    from hil_plant.config import resolve_config
    from hil_plant.rigs import rig_names

    if text not in rig_names() and not Path(text).is_absolute():
        beside = plan_dir / text
        if beside.exists():
            return beside
    # a rig name, or a path from the working folder (else an error naming the shipped configs)
    return resolve_config(text)


def _load_values(
    section: Section, config: PlantConfig, loads: tuple[str, ...], skip: frozenset[str]
) -> dict[str, float]:
    model = config.model
    values: dict[str, float] = {}
    for key in section.data:
        if key in skip:
            continue
        if key not in loads:
            raise section.error(str(key), f"not a load of plant {model.name} (loads: {', '.join(loads)})")
        low, high = model.input_limits[model.input_names.index(key)]
        values[key] = section.number(key, low=low, high=high)
    return values


def _setpoint(raw: Any, section: Section, key: str) -> SetpointProgram:
    if isinstance(raw, int | float) and not isinstance(raw, bool):
        return Step(as_number(raw, section.error, key))
    spec = section.section(key)
    if len(spec.data) != 1:
        raise section.error(
            key, "a number, or one of {step: ...}, {ramp: {...}}, {square: {...}}, {sine: {...}}"
        )
    ((kind, _),) = spec.data.items()
    if kind == "step":
        return Step(spec.number("step"))
    if kind == "ramp":
        ramp = spec.section("ramp")
        ramp.check_keys({"to", "over_s"}, {"to", "over_s"})
        return Ramp(
            ramp.number("to"), ramp.number("over_s", low=0.0, high=MAX_DURATION_S, low_inclusive=False)
        )
    if kind == "square":
        square = spec.section("square")
        square.check_keys({"low", "high", "period_s", "first"}, {"low", "high", "period_s"})
        low, high = square.number("low"), square.number("high")
        if not low < high:
            raise square.error("high", f"must be above low ({low:g})")
        period = square.number("period_s", low=0.0, high=MAX_DURATION_S, low_inclusive=False)
        return Square(low, high, period, square.string("first", "high", choices=("high", "low")))
    if kind == "sine":
        sine = spec.section("sine")
        sine.check_keys({"amplitude", "period_s"}, {"amplitude", "period_s"})
        return Sine(
            sine.number("amplitude", low=0.0, low_inclusive=False),
            sine.number("period_s", low=0.0, high=MAX_DURATION_S, low_inclusive=False),
        )
    raise spec.error(str(kind), "unknown setpoint kind (step, ramp, square, sine)")


def _criterion(section: Section, name: str, plant_outputs: tuple[str, ...]) -> CriterionSpec:
    path = key_path(section.path, name)
    if name not in CRITERIA:
        raise section.error(name, f"unknown criterion (known: {', '.join(CRITERIA)})")
    definition = CRITERIA[name]
    raw = section.data[name]
    if name == "no_rx_timeout" and isinstance(raw, bool):
        if not raw:
            raise section.error(name, "false means no criterion: leave it out")
        return CriterionSpec(name, 0.0, path)
    if isinstance(raw, int | float) and not isinstance(raw, bool):
        return CriterionSpec(name, as_number(raw, section.error, name, low=0.0), path)
    spec = section.section(name)
    spec.check_keys(definition.options | {"max"}, {"max"})
    limit = spec.number("max", low=0.0)
    options: dict[str, Any] = {}
    if "band_pct" in spec.data:
        options["band_pct"] = spec.number("band_pct", low=0.1, high=50.0)
    if "band" in spec.data:
        if "band_pct" in spec.data:
            raise spec.error("band", "give band or band_pct, not both")
        options["band"] = spec.number("band", low=0.0, low_inclusive=False)
    if "window_s" in spec.data:
        options["window_s"] = spec.number("window_s", low=0.0, high=MAX_DURATION_S, low_inclusive=False)
    if "after_s" in spec.data:
        options["after_s"] = spec.number("after_s", low=0.0, high=MAX_DURATION_S)
    if "signals" in spec.data:
        signals = spec.data["signals"]
        if not isinstance(signals, list) or not signals:
            raise spec.error("signals", "must be a non-empty list of readings")
        for i, signal in enumerate(signals):
            if signal not in plant_outputs:
                raise spec.error(
                    f"signals[{i}]", f"{signal!r} is not a reading (readings: {', '.join(plant_outputs)})"
                )
        options["signals"] = tuple(signals)
    if "states" in spec.data:
        states = spec.data["states"]
        if not isinstance(states, list) or not states:
            raise spec.error("states", f"must be a list of plant states ({', '.join(PLANT_STATES)})")
        for i, state in enumerate(states):
            if state not in PLANT_STATES:
                raise spec.error(
                    f"states[{i}]", f"{state!r} is not a plant state ({', '.join(PLANT_STATES)})"
                )
        options["states"] = tuple(PLANT_STATES[s] for s in states)
    return CriterionSpec(name, limit, path, **options)


def _criteria(parent: Section, outputs: tuple[str, ...], step: StepSpec | None) -> tuple[CriterionSpec, ...]:
    if "criteria" not in parent.data:
        return ()
    section = parent.section("criteria")
    found = []
    for name in section.data:
        criterion = _criterion(section, str(name), outputs)
        needs = criterion.definition.needs
        if step is not None:
            has_edges = step.setpoint is not None and step.setpoint.edge_s(0) is not None
            disturbed = bool(step.load) or step.faults is not None
            if needs == "response" and not (has_edges or disturbed):
                raise section.error(
                    str(name), "needs a setpoint step or square wave, a load change or a fault"
                )
            if needs == "disturbance" and not disturbed:
                raise section.error(str(name), "needs a load change or a fault in the step")
            if needs == "fault" and step.faults is None:
                raise section.error(str(name), "needs a fault script in the step")
        elif needs != "any":
            raise section.error(str(name), "is judged on a step: put it in a step's criteria")
        found.append(criterion)
    return tuple(found)


def _faults(step: Section, plan_dir: Path, config: PlantConfig) -> FaultSource:
    raw = step.data["faults"]
    where = f"{step.file}: {key_path(step.path, 'faults')}"
    if isinstance(raw, str):
        path = Path(raw)
        if not path.is_absolute():
            path = plan_dir / path
        source = FaultSource(str(path), path=path)
    elif isinstance(raw, dict | list):
        if isinstance(raw, dict) and set(raw) == {"file"}:
            return _faults(Section({"faults": raw["file"]}, step.file, step.path), plan_dir, config)
        source = FaultSource(where, data=raw)
    else:
        raise step.error("faults", "a fault script's path, or the script inline (a mapping or a list)")
    source.hooks(config)  # a bad script fails at load, with its own key path
    return source


def parse_plan(data: Any, file: str, plan_dir: Path | None = None) -> Plan:
    """A validated plan from YAML data; ``file`` names it in errors."""
    from hil_plant.config import load_config

    plan_dir = plan_dir if plan_dir is not None else Path(file).resolve().parent
    root = Section(data, file)
    root.check_keys(TOP_LEVEL_KEYS, required={"config", "initial", "steps"})
    config_text = root.string("config")
    config = load_config(_resolve_config(config_text, plan_dir))
    # effects of the rig's library attached as disturbances: the steps' fault scripts ramp them
    effects = root.data.get("effects") or []
    if not isinstance(effects, list) or not all(isinstance(e, str) for e in effects):
        raise root.error("effects", f"must be a list of effect ids, got {effects!r}")
    if effects:
        config = config.with_effects(effects, f"{file}: effects")
    model = config.model
    outputs = tuple(model.output_names)
    rig = config.rig
    signal = root.string("signal", rig.acceptance_signal)
    if signal not in outputs:
        raise root.error("signal", f"{signal!r} is not a reading of plant {model.name}")
    if rig.setpoint_of(signal) is None:
        raise root.error(
            "signal",
            f"no setpoint message commands {signal!r} (rig {rig.name} commands: {rig.acceptance_signal})",
        )
    loads = tuple(n for n in model.input_names if n.startswith("load_"))
    initial = root.section("initial")
    initial.check_keys(frozenset({"setpoint", *loads}), {"setpoint"})
    initial_setpoint = initial.number("setpoint")
    initial_load = _load_values(initial, config, loads, frozenset({"setpoint"}))
    settle_s = root.number("settle_s", 1.0, low=0.0, high=MAX_DURATION_S)
    description = root.data.get("description", "")
    if not isinstance(description, str):
        raise root.error("description", "must be a string")
    name = root.string("name", Path(file).stem)
    raw_steps = root.data["steps"]
    if not isinstance(raw_steps, list) or not raw_steps:
        raise root.error("steps", "must be a non-empty list of steps")
    steps = []
    for index, raw in enumerate(raw_steps):
        step = Section(raw, file, f"steps[{index}]")
        step.check_keys(STEP_KEYS, {"duration_s"})
        duration = step.number("duration_s", low=0.0, high=MAX_DURATION_S, low_inclusive=False)
        setpoint = _setpoint(step.data["setpoint"], step, "setpoint") if "setpoint" in step.data else None
        if isinstance(setpoint, Square) and duration + 1e-9 < 0.5 * setpoint.period_s:
            raise step.error("setpoint", "the square wave needs a duration of at least half its period")
        load = _load_values(step.section("load"), config, loads, frozenset()) if "load" in step.data else {}
        if "load" in step.data and not load:
            raise step.error("load", "an empty load change")
        faults = _faults(step, plan_dir, config) if "faults" in step.data else None
        step_name = step.string("name", f"step {index + 1}")
        step_description = step.string("description", "")
        spec = StepSpec(index, step_name, duration, step.path, setpoint, load, faults, (), step_description)
        criteria = _criteria(step, outputs, spec)
        for criterion in criteria:
            if criterion.name == "steady_state_error" and criterion.window_s > duration:
                raise step.error(
                    "criteria.steady_state_error.window_s", f"longer than the step ({duration:g} s)"
                )
        steps.append(
            StepSpec(
                index, step_name, duration, step.path, setpoint, load, faults, criteria, step_description
            )
        )
    plan_criteria = _criteria(root, outputs, None)
    return Plan(
        file,
        name,
        description,
        config,
        signal,
        initial_setpoint,
        initial_load,
        settle_s,
        tuple(steps),
        plan_criteria,
    )


def load_plan(path: str | Path) -> Plan:
    """Read and validate an acceptance plan file."""
    return parse_plan(load_yaml(path), str(path), Path(path).resolve().parent)


def criterion_unit(criterion: CriterionSpec, signal_unit: str) -> str:
    unit = criterion.definition.unit
    return unit.replace("signal", signal_unit) if "signal" in unit else unit


#: unit suffixes of canonical names and how a report writes them, longest suffix first
_SIGNAL_UNITS: tuple[tuple[str, str], ...] = (
    ("_rad_s", "rad/s"),
    ("_deg_s", "deg/s"),
    ("_mm_s", "mm/s"),
    ("_m_s", "m/s"),
    ("_lpm", "l/min"),
    ("_pct", "%"),
    ("_rad", "rad"),
    ("_deg", "deg"),
    ("_bar", "bar"),
    ("_kg", "kg"),
    ("_Nm", "N m"),
    ("_mm", "mm"),
    ("_mA", "mA"),
    ("_m", "m"),
    ("_N", "N"),
)


def signal_unit(signal: str) -> str:
    """The unit in a canonical name: ``speed_rad_s`` -> ``rad/s``, ``angle_deg`` -> ``deg``."""
    for suffix, unit in _SIGNAL_UNITS:
        if signal.endswith(suffix):
            return unit
    return ""
