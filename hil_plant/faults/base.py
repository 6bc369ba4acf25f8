"""What every fault kind is built from: its target, its parameters, and the frame it acts in.

A kind (one class per kind, registered in ``hil_plant.faults.registry``) is built once at load from
its script entry and then called by the injector only while its entry is active::

    start(frame)                      the entry became active (capture the value to hold, ...)
    apply_readings(readings, frame)   sensor kinds: change readings in place, before encoding
    apply_commands(commands, frame)   actuator kinds: change the step's inputs in place
    apply_params(values, base, frame) plant kinds: parameter name -> value, on top of ``base``
    apply_rx(frames, frame) -> list   bus kinds: the frames the plant received, before decoding
    apply_tx(frames, frame) -> list   bus kinds: the frames the plant is about to send
    stop() -> frames                  the entry ended; frames it still held go out (delay, reorder)
    reset()                           the test bench reset the plant: forget held values and filters

``hooks`` says which ``apply_*`` a kind implements, so the injector calls only those. A kind's
magnitude (``ramp_s``) arrives as ``frame.level`` in [0, 1]; each kind says what a partial level
means (a bias of ``level * offset``, a leakage conductance interpolated linearly, ...).

Parameters of a kind are declared in ``PARAMS`` (numbers with bounds); ``ONE_OF`` names keys of
which exactly one must be given. Errors at load name the file, the entry and the key:
``ConfigError("<file>", "faults[2] (leak): leakage_factor: 0.5 is outside [1, 1e+06]")``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any, ClassVar

import can
import numpy as np

from hil_plant.config import rig_effects
from hil_plant.errors import ConfigError, InputError
from hil_plant.yaml_io import Section, as_number

if TYPE_CHECKING:
    from hil_plant.bus.signal_map import SignalMap, SignalRef
    from hil_plant.config import PlantConfig
    from hil_plant.models.base import ModelParams, PlantModel
    from hil_plant.models.compose import Attachment

__all__ = [
    "HOOK_COMMANDS",
    "HOOK_PARAMS",
    "HOOK_READINGS",
    "HOOK_RX",
    "HOOK_TX",
    "BuildContext",
    "EntrySection",
    "FaultFrame",
    "FaultKind",
    "Param",
    "Target",
]

HOOK_READINGS = "readings"
HOOK_COMMANDS = "commands"
HOOK_PARAMS = "params"
HOOK_RX = "rx"
HOOK_TX = "tx"
BUS_HOOKS = frozenset({HOOK_RX, HOOK_TX})

#: Status readings the loop adds to the model's readings; conditions may use them, faults may not
#: target them (they are the emulator's own bookkeeping, not a sensor).
STATUS_NAMES: tuple[str, ...] = ("plant_state", "rx_timeout", "overrun_count")


class EntrySection(Section):
    """One script entry: errors read ``<file>: <entry label>: <key>: <what>``."""

    def __init__(self, data: Any, file: str, label: str) -> None:
        if not isinstance(data, dict):
            raise ConfigError(file, f"{label}: must be a mapping, got {type(data).__name__}")
        super().__init__(data, file, "")
        self.label = label

    def error(self, key: str, what: str) -> ConfigError:
        return ConfigError(self.file, f"{self.label}: {key}: {what}" if key else f"{self.label}: {what}")

    def section(self, key: str) -> Section:
        """A mapping inside the entry: its errors keep the entry's label (``faults[0] (e): set.x``)."""
        return Section(self.data.get(key), self.file, f"{self.label}: {key}")


@dataclass(frozen=True)
class Param:
    """A numeric parameter of a kind. ``default=None`` with ``required=True``: it must be given."""

    default: float | None = None
    low: float = -math.inf
    high: float = math.inf
    low_inclusive: bool = True
    integer: bool = False
    required: bool = False
    unit: str = ""
    help: str = ""

    def parse(self, value: Any, section: EntrySection, key: str) -> float:
        if self.integer:
            if isinstance(value, bool) or not isinstance(value, int):
                raise section.error(key, f"must be an integer, got {value!r}")
            if not self.low <= value <= self.high:
                raise section.error(key, f"{value} is outside [{self.low:g}, {self.high:g}]")
            return float(value)
        return as_number(value, section.error, key, self.low, self.high, self.low_inclusive)

    def check(self, value: float) -> str | None:
        """Why ``value`` is not acceptable (a bench FaultValue), or None."""
        if not math.isfinite(value):
            return f"{value!r} is not finite"
        if self.integer and value != round(value):
            return f"{value!r} is not an integer"
        too_low = value < self.low if self.low_inclusive else value <= self.low
        if too_low or value > self.high:
            return f"{value:g} is outside [{self.low:g}, {self.high:g}]"
        return None


@dataclass(frozen=True)
class Target:
    """What an entry acts on, resolved at load.

    ``role`` is ``reading`` or ``command`` (a canonical signal), ``param`` (a model parameter) or
    ``message`` (a CAN frame ID; ``direction`` rx: the plant receives it, tx: the plant sends it).
    """

    text: str
    role: str
    name: str
    frame_id: int = 0
    is_extended_id: bool = False
    direction: str = ""
    length: int = 8


@dataclass
class FaultFrame:
    """The current frame as one active entry sees it; updated in place by the injector."""

    t_s: float = 0.0
    index: int = 0
    period_s: float = 1.0e-3
    started_s: float = 0.0
    level: float = 1.0
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    # readings as sent in the previous frame (after every sensor fault), commands as applied
    last_readings: dict[str, float] = field(default_factory=dict)
    last_commands: dict[str, float] = field(default_factory=dict)

    @property
    def elapsed_s(self) -> float:
        """Plant time since this occurrence started."""
        return self.t_s - self.started_s


class BuildContext:
    """What a kind may look at while it is built: the plant config and, lazily, its signal map."""

    def __init__(self, config: PlantConfig, where: str) -> None:
        self.config = config
        self.model: PlantModel = config.model
        self.where = where

    def fault_targets(self, kind: str) -> tuple[str, ...]:
        """The parameters (or commands) fault ``kind`` may change on this rig (``Rig.fault_targets``)."""
        return tuple(self.config.rig.fault_targets.get(kind, ()))

    def attachment(self, effect_id: str) -> Attachment:
        """How the rig's library attaches effect ``effect_id`` (its parameters as the rig declares
        them); the script has attached it to this config's equations."""
        module = rig_effects(self.config.rig, self.where)
        return next(a for a in module.ATTACHMENTS if a.effect_id == effect_id)

    @cached_property
    def signal_map(self) -> SignalMap:
        """The config's DBC signal map (loaded only when a kind needs the bus)."""
        from hil_plant.runtime.settings import LoopSettings

        return LoopSettings.from_config(self.config).signal_map

    @property
    def base_params(self) -> ModelParams:
        return self.config.params

    @property
    def param_names(self) -> tuple[str, ...]:
        return self.model.params_type.field_names()

    def reading_names(self) -> tuple[str, ...]:
        return tuple(self.model.output_names)

    def command_names(self) -> tuple[str, ...]:
        return tuple(self.model.input_names)

    def _dbc_signal(self, text: str, role: str) -> str | None:
        """The canonical name a ``Message.Signal`` target maps to in ``role``, else None."""
        if text.count(".") != 1:
            return None
        message_name, signal_name = text.split(".")
        try:
            signal_map = self.signal_map
        except InputError:
            return None
        canonical = signal_map.canonical_name_of(message_name, signal_name)
        if canonical is None or signal_map.signals[canonical].role != role:
            return None
        return canonical

    def reading(self, text: str) -> Target:
        """A canonical reading, or the ``Message.Signal`` that carries one."""
        name = text if text in self.model.output_names else self._dbc_signal(text, "readings")
        if name is None or name not in self.model.output_names:
            raise ValueError(
                f"{text!r} is not a reading of plant {self.model.name} "
                f"(readings: {', '.join(self.model.output_names)}; or the DBC Message.Signal of one)"
            )
        return Target(text, "reading", name)

    def command(self, text: str) -> Target:
        """A model input (canonical command), or the ``Message.Signal`` that carries one."""
        name = text if text in self.model.input_names else self._dbc_signal(text, "commands")
        if name is None or name not in self.model.input_names:
            raise ValueError(
                f"{text!r} is not a command (model input) of plant {self.model.name} "
                f"(inputs: {', '.join(self.model.input_names)}; or the DBC Message.Signal of one)"
            )
        return Target(text, "command", name)

    def param(self, text: str, allowed: Collection[str] | None = None) -> Target:
        """A numeric model parameter, restricted to ``allowed`` when given."""
        names = [n for n in self.param_names if not isinstance(getattr(self.base_params, n), bool)]
        choices = [n for n in names if allowed is None or n in allowed]
        if text not in choices:
            if not choices:
                raise ValueError(f"plant {self.model.name} has no parameter this kind can change")
            what = "a parameter of" if allowed is None else "a parameter this kind can change on"
            raise ValueError(
                f"{text!r} is not {what} plant {self.model.name} (choose from: {', '.join(choices)})"
            )
        return Target(text, "param", text)

    def message(self, text: str) -> Target:
        """A DBC message the plant receives (rx) or sends (tx) per its signal map."""
        signal_map = self.signal_map
        roles = signal_map.message_roles
        usable = {name: role for name, role in roles.items() if role in ("commands", "readings")}
        if text not in usable:
            if text in roles:
                raise ValueError(
                    f"the plant neither sends nor receives {text!r} (it is a {roles[text]} message "
                    "between other nodes)"
                )
            raise ValueError(
                f"{text!r} is not a message the plant sends or receives "
                f"(messages: {', '.join(sorted(usable))})"
            )
        message = signal_map.dbc.message(text)
        return Target(
            text,
            "message",
            text,
            frame_id=int(message.frame_id),
            is_extended_id=bool(message.is_extended_frame),
            direction="rx" if usable[text] == "commands" else "tx",
            length=int(message.length),
        )

    def signal_ref(self, canonical_name: str) -> SignalRef | None:
        """The DBC signal that carries ``canonical_name``, if the signal map has one."""
        return self.signal_map.signals.get(canonical_name)


class FaultKind:
    """Base of the fault kinds (module docstring). Subclasses set the class attributes."""

    NAME: ClassVar[str] = ""
    FAMILY: ClassVar[str] = ""
    SUMMARY: ClassVar[str] = ""
    PARAMS: ClassVar[dict[str, Param]] = {}
    #: keys of which exactly one must be given (empty: no such group)
    ONE_OF: ClassVar[tuple[str, ...]] = ()
    #: keys beyond PARAMS that ``parse_extra`` reads (strings, lists, mappings)
    EXTRA_KEYS: ClassVar[frozenset[str]] = frozenset()
    #: whether ``ramp_s`` means something for this kind
    RAMPABLE: ClassVar[bool] = False
    #: the parameter a bench FaultValue sets (``bench_value: true``); None: the kind has none
    BENCH_PARAM: ClassVar[str | None] = None

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        self.target = target
        # what the kind acts on: a reading's, command's or parameter's canonical name, a message's name
        self.name = target.name
        self.values = values
        self.affected = 0  # values or frames this entry changed, for the end event
        self.hooks: frozenset[str] = self.hooks_for(target)
        # per instance: a kind whose parameters depend on its target picks the one a FaultValue sets
        self.bench_param: str | None = self.BENCH_PARAM

    # -------------------------------------------------------------------------- building

    @classmethod
    def resolve_target(cls, text: str, ctx: BuildContext) -> Target:
        """The target an entry names; ``ValueError`` with the reason when this kind cannot take it."""
        raise NotImplementedError

    @classmethod
    def hooks_for(cls, target: Target) -> frozenset[str]:
        """The ``apply_*`` the injector calls for an entry on ``target`` (the family's choice)."""
        return frozenset()

    @classmethod
    def effects_for(cls, data: Mapping[str, Any], config: PlantConfig) -> tuple[str, ...]:
        """The effects of the rig's library (``Rig.effects``) an entry of this kind acts through: the
        script attaches them to the rig's equations before any entry is built. ``data`` is the raw
        entry, not yet checked."""
        return ()

    @classmethod
    def allowed_keys(cls) -> frozenset[str]:
        return frozenset(cls.PARAMS) | cls.EXTRA_KEYS

    @classmethod
    def build(cls, entry: EntrySection, ctx: BuildContext) -> FaultKind:
        """Parse the entry's target and parameters (the common keys are the script's)."""
        target_text = entry.data.get("target")
        if target_text is None:
            raise entry.error("target", "missing required key (what the fault acts on)")
        if isinstance(target_text, int) and not isinstance(target_text, bool):
            target_text = str(target_text)
        if not isinstance(target_text, str) or not target_text.strip():
            raise entry.error("target", f"must be a name, got {target_text!r}")
        try:
            target = cls.resolve_target(target_text.strip(), ctx)
        except ValueError as err:
            raise entry.error("target", str(err)) from None
        given = [key for key in cls.ONE_OF if key in entry.data]
        if cls.ONE_OF and len(given) != 1:
            what = "give exactly one of" if given else "missing: give one of"
            raise entry.error(
                given[-1] if len(given) > 1 else cls.ONE_OF[0], f"{what} {', '.join(cls.ONE_OF)}"
            )
        values: dict[str, float] = {}
        for key, param in cls.PARAMS.items():
            if key in entry.data:
                values[key] = param.parse(entry.data[key], entry, key)
            elif key in cls.ONE_OF:
                continue
            elif param.required:
                hint = f" ({param.help})" if param.help else ""
                raise entry.error(key, f"missing required number{hint}")
            elif param.default is not None:
                values[key] = param.default
        return cls(target, values, entry, ctx)

    def set_bench_value(self, value: float) -> str | None:
        """Take a bench FaultValue as the magnitude; why not, or None when taken."""
        name = self.bench_param
        if name is None:
            return f"kind {self.NAME} has no magnitude a FaultValue could set"
        problem = self.PARAMS[name].check(value)
        if problem is not None:
            return f"FaultValue for {name}: {problem}"
        self.values[name] = float(value)
        self.on_values_changed()
        return None

    def on_values_changed(self) -> None:
        """Recompute what depends on ``values`` (after a bench FaultValue)."""

    def full_params(self, base: ModelParams) -> dict[str, Any] | None:
        """The parameter values at full magnitude, checked at load; None: nothing to check."""
        if HOOK_PARAMS not in self.hooks:
            return None
        values: dict[str, Any] = {}
        self.apply_params(values, base, FaultFrame(level=1.0))
        self.affected = 0
        return values

    @property
    def needs_bus(self) -> bool:
        """Whether the kind acts only on CAN frames (nothing to do in a batch simulation)."""
        return bool(self.hooks) and self.hooks <= BUS_HOOKS

    def describe(self) -> dict[str, Any]:
        """JSON-ready parameters, for the events."""
        return {
            key: int(value) if key in self.PARAMS and self.PARAMS[key].integer else value
            for key, value in self.values.items()
        }

    # -------------------------------------------------------------------------- running

    def start(self, frame: FaultFrame) -> None:
        """The entry became active."""

    def stop(self) -> list[can.Message]:
        """The entry ended; frames still held, to be passed on in the next frame of their direction."""
        return []

    def reset(self) -> None:
        """The plant was reset by the test bench: forget held values, filters and queues."""

    def change_signal(
        self, signals: dict[str, float], frame: FaultFrame, change: Callable[[float, FaultFrame], float]
    ) -> None:
        """Replace this kind's signal in ``signals`` (the readings or the commands of the frame) by
        ``change(value, frame)``, counting the frames it changed; a signal not there is left alone."""
        value = signals.get(self.name)
        if value is None:
            return
        new = change(float(value), frame)
        if new != value:
            self.affected += 1
        signals[self.name] = new

    def apply_readings(self, readings: dict[str, float], frame: FaultFrame) -> None:
        """Change readings in place (sensor kinds)."""

    def apply_commands(self, commands: dict[str, float], frame: FaultFrame) -> None:
        """Change the step's inputs in place (actuator kinds)."""

    def apply_params(self, values: dict[str, Any], base: ModelParams, frame: FaultFrame) -> None:
        """Set parameter values by name on top of ``base`` and earlier entries (plant kinds)."""

    def apply_rx(self, frames: list[can.Message], frame: FaultFrame) -> list[can.Message]:
        return frames

    def apply_tx(self, frames: list[can.Message], frame: FaultFrame) -> list[can.Message]:
        return frames


def current_value(values: dict[str, Any], base: ModelParams, name: str) -> float:
    """A parameter as earlier entries left it this frame, else the config's."""
    return float(values[name]) if name in values else float(getattr(base, name))


def walked(rate_per_s: float, elapsed_s: float, limit: float | None) -> float:
    """How far a drifting quantity has walked at ``rate_per_s`` after ``elapsed_s``, within
    +-``limit`` when given."""
    change = rate_per_s * elapsed_s
    if limit is not None:
        change = max(-limit, min(limit, change))
    return change


def interpolate(nominal: float, faulted: float, level: float) -> float:
    """``nominal`` at level 0, ``faulted`` at level 1: the ramp of most kinds."""
    if level >= 1.0:
        return faulted
    return nominal + (faulted - nominal) * level


class HoldingKind(FaultKind):
    """A kind that holds its signal at one value (a stuck sensor, a stuck valve): its ``value``
    parameter, else the signal as it was in the frame before the entry started (``previous``), else
    the first value it sees. Mixed in ahead of the family's base: ``class Stuck(HoldingKind,
    SensorKind)``."""

    BENCH_PARAM = "value"

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        self._held: float | None = None

    def previous(self, frame: FaultFrame) -> Mapping[str, float]:
        """The signals of the frame before (the readings sent, or the commands applied)."""
        raise NotImplementedError

    def start(self, frame: FaultFrame) -> None:
        self._held = self.values.get("value")
        if self._held is None:
            last = self.previous(frame).get(self.name)
            self._held = float(last) if last is not None else None

    def on_values_changed(self) -> None:
        self._held = self.values.get("value", self._held)

    def held(self, value: float, frame: FaultFrame) -> float:
        """The value held; ``value`` becomes it when nothing was seen before the start."""
        if self._held is None:
            self._held = value
        return self._held


class NoiseKind(FaultKind):
    """White Gaussian noise on the kind's signal, ``level * std``, drawn from the script's seeded
    generator (a noisy sensor, a noisy drive). Mixed in ahead of the family's base."""

    RAMPABLE = True
    BENCH_PARAM = "std"

    def noisy(self, value: float, frame: FaultFrame) -> float:
        return value + float(frame.rng.normal(0.0, self.values["std"] * frame.level))
