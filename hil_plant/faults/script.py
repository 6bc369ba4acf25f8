"""Fault scripts: which faults, on what, when they begin and when they end (YAML).

::

    description: speed sensor sticks during the run-up, then the motor starts to leak
    seed: 7                               # of every random choice (noise, drop, corrupt); default 0
    faults:
      - id: speed_stuck                   # optional, unique; default fault<index>
        kind: stuck                       # hil_plant.faults.registry.KINDS
        target: speed_rad_s               # reading, command, parameter or DBC message (per kind)
        when: "speed_rad_s > 45"          # trigger: at_s | when | after | on_bench (exactly one)
        duration_s: 1.0                   # end: duration_s and/or until; neither: permanent
      - id: leak
        kind: leakage
        target: Ripl_Nsm5
        leakage_factor: 30                # the kind's own parameters
        after: speed_stuck                # starts when speed_stuck starts (after_edge: end: ends)
        delay_s: 0.5                      # after the trigger fires (when, after, on_bench)
        ramp_s: 0.5                       # magnitude from 0 to full over 0.5 s (rampable kinds)
      - kind: bias
        target: p_motor_in_bar
        offset: 5.0
        on_bench: 3                       # FaultTrigger FaultId 3: FaultOn 1 starts, 0 ends it
        bench_value: true                 # FaultValue sets the kind's magnitude (here: offset)
      - kind: drop
        target: HstValveCmd
        probability: 0.5
        at_s: 2.0
        duration_s: 0.05
        repeat: {count: 5, period_s: 0.2} # five occurrences, 0.2 s from start to start
        bit: 7                            # its bit in PlantStatus.ActiveFaults

Triggers and ends, in plant time on the loop's frame grid (an entry is active in the frames
``t >= start`` and ``t < start + duration_s``):

``at_s``         the first frame at or after at_s.
``when``         the first frame whose condition holds (``hil_plant.faults.expressions``; names are
                 the plant's readings and commands, ``t``, and the status ``plant_state``,
                 ``rx_timeout``, ``overrun_count``). Conditions are evaluated once per frame, at its
                 start, on the plant's true values: the readings of the state at ``t`` (before any
                 sensor fault) and the commands last decoded (before any actuator fault).
``after``        when the entry named starts (or ends, with ``after_edge: end``).
``on_bench``     a FaultTrigger frame from the test bench with that FaultId: FaultOn 1 starts the
                 entry (again, after it ended), FaultOn 0 ends it.
``until``        a condition, checked from the frame after the start: the first frame it holds,
                 the entry ends.

A trigger fires once (``on_bench`` each time the bench says so); ``repeat`` makes ``count``
occurrences in all, each ``period_s`` after the start of the one before, whatever started the
first. An occurrence that comes due while the previous one is still active is skipped (and
recorded as such).

``bit`` (0..23) is the entry's bit in ``PlantStatus.ActiveFaults`` while it is active; the default
is the FaultId for ``on_bench`` entries (the DBC's "bit n = fault id n") and the entry's index
otherwise (none from index 24 on); ``bit: null`` gives none.

Every error names the file (or the plan and key path that holds an inline script), the entry and
the key: ``error: configs/faults/x.yaml: faults[1] (leak): target: 'Ripl' is not a parameter ...``.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Collection
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from hil_plant.errors import ConfigError
from hil_plant.faults.base import HOOK_PARAMS, STATUS_NAMES, BuildContext, EntrySection, FaultKind
from hil_plant.faults.expressions import Condition, ExpressionError, parse_condition
from hil_plant.faults.registry import KINDS, get_kind, kinds_by_family
from hil_plant.suggest import closest
from hil_plant.yaml_io import Section

if TYPE_CHECKING:
    from hil_plant.config import PlantConfig

__all__ = [
    "COMMON_KEYS",
    "FaultEntry",
    "FaultScript",
    "Repeat",
    "Trigger",
    "condition_names",
]

TOP_LEVEL_KEYS = frozenset({"description", "seed", "faults"})
TRIGGER_KEYS: tuple[str, ...] = ("at_s", "when", "after", "on_bench")
COMMON_KEYS = frozenset(
    {
        "id",
        "kind",
        "target",
        "description",
        *TRIGGER_KEYS,
        "after_edge",
        "delay_s",
        "bench_value",
        "duration_s",
        "until",
        "ramp_s",
        "repeat",
        "bit",
    }
)
ACTIVE_FAULT_BITS = 24  # PlantStatus.ActiveFaults
MAX_FAULT_ID = 255  # FaultTrigger.FaultId is 8 bits
MAX_TIME_S = 1.0e7
_ID_PATTERN = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")


@dataclass(frozen=True)
class Trigger:
    """What starts an entry (exactly one of the four ways)."""

    way: str  # "at_s", "when", "after", "on_bench"
    at_s: float = 0.0
    when: Condition | None = None
    after: str = ""
    after_edge: str = "start"
    fault_id: int = -1
    delay_s: float = 0.0

    def describe(self) -> str:
        delay = f" + {self.delay_s:g} s" if self.delay_s else ""
        if self.way == "at_s":
            return f"at_s {self.at_s:g}"
        if self.way == "when":
            return f"when: {self.when}{delay}"
        if self.way == "after":
            return f"after {self.after} {self.after_edge}s{delay}"
        return f"bench FaultId {self.fault_id}{delay}"


@dataclass(frozen=True)
class Repeat:
    count: int
    period_s: float


@dataclass
class FaultEntry:
    """One scheduled fault: a built kind, its trigger and its end."""

    index: int
    id: str
    label: str
    kind_name: str
    kind: FaultKind
    trigger: Trigger
    duration_s: float | None
    until: Condition | None
    ramp_s: float
    repeat: Repeat | None
    bit: int | None
    bench_value: bool
    description: str = ""

    @property
    def family(self) -> str:
        return self.kind.FAMILY

    @property
    def target(self) -> str:
        return self.kind.target.text


@dataclass
class FaultScript:
    """A parsed, checked fault script for one plant config."""

    where: str
    config: PlantConfig
    entries: list[FaultEntry]
    seed: int = 0
    description: str = ""

    def by_id(self, entry_id: str) -> FaultEntry:
        for entry in self.entries:
            if entry.id == entry_id:
                return entry
        raise KeyError(entry_id)

    def not_applicable_without_bus(self) -> list[tuple[FaultEntry, str]]:
        """Entries that do nothing in a batch simulation, each with the reason."""
        found: list[tuple[FaultEntry, str]] = []
        for entry in self.entries:
            if entry.kind.needs_bus:
                found.append(
                    (entry, f"kind {entry.kind_name} acts on CAN frames, and a batch run has no bus")
                )
            elif entry.trigger.way == "on_bench":
                found.append((entry, "its on_bench trigger needs the test bench's FaultTrigger frames"))
        return found

    @classmethod
    def from_data(cls, data: Any, config: PlantConfig, where: str) -> FaultScript:
        """Parse a script from YAML data: a mapping (``faults``, ``seed``, ``description``) or a
        bare list of entries."""
        if isinstance(data, list):
            data = {"faults": data}
        root = Section(data, where)
        root.check_keys(TOP_LEVEL_KEYS, required={"faults"})
        seed = root.integer("seed", 0, low=0, high=2**63 - 1)
        description = root.data.get("description", "")
        if not isinstance(description, str):
            raise root.error("description", "must be a string")
        raw_entries = root.data["faults"]
        if raw_entries is None:
            raw_entries = []
        if not isinstance(raw_entries, list):
            raise root.error("faults", f"must be a list of fault entries, got {type(raw_entries).__name__}")
        # an entry that acts through an effect (``kind: effect``, an alias of one) needs it attached
        # to the rig's equations before the run starts
        effects: list[str] = []
        for index, raw in enumerate(raw_entries):
            if isinstance(raw, dict) and isinstance(raw.get("kind"), str) and raw["kind"] in KINDS:
                wanted = get_kind(raw["kind"]).effects_for(raw, config)
                # an effect the rig lacks is this entry's error: its label and key say where
                config.check_effects(wanted, f"{where}: {_label(index, raw)}: target")
                effects += wanted
        if effects:
            config = config.with_effects(effects, where)
        ctx = BuildContext(config, where)
        names = condition_names(config)
        entries: list[FaultEntry] = []
        seen_ids: dict[str, str] = {}
        for index, raw in enumerate(raw_entries):
            entry = _parse_entry(index, raw, ctx, names, where)
            if entry.id in seen_ids:
                raise ConfigError(
                    where, f"{entry.label}: id: {entry.id!r} is also the id of {seen_ids[entry.id]}"
                )
            seen_ids[entry.id] = entry.label
            entries.append(entry)
        _check_after(entries, where)
        return cls(where, config, entries, seed, description)


def condition_names(config: PlantConfig) -> tuple[str, ...]:
    """The names a condition may use on this plant."""
    model = config.model
    return (*model.output_names, *model.input_names, *STATUS_NAMES, "t")


def _label(index: int, raw: Any) -> str:
    if isinstance(raw, dict) and isinstance(raw.get("id"), str) and raw["id"]:
        return f"faults[{index}] ({raw['id']})"
    return f"faults[{index}]"


def _condition(entry: EntrySection, key: str, names: Collection[str]) -> Condition:
    try:
        return parse_condition(entry.data[key], names)
    except ExpressionError as err:
        source = entry.data[key]
        shown = f"{source!r}: " if isinstance(source, str) else ""
        raise entry.error(key, f"{shown}{err}") from None


def _parse_entry(index: int, raw: Any, ctx: BuildContext, names: Collection[str], where: str) -> FaultEntry:
    label = _label(index, raw)
    entry = EntrySection(raw, where, label)
    data = entry.data

    entry_id = data.get("id", f"fault{index}")
    if not isinstance(entry_id, str) or not _ID_PATTERN.match(entry_id):
        raise entry.error("id", f"must be a name of letters, digits, '_', '-' or '.', got {entry_id!r}")

    kind_name = data.get("kind")
    if kind_name is None:
        raise entry.error("kind", "missing required key")
    if not isinstance(kind_name, str) or kind_name not in KINDS:
        match = closest(str(kind_name), KINDS)
        if match is not None:
            raise entry.error("kind", f"unknown kind {kind_name!r} (did you mean `{match}`?)")
        families = "; ".join(f"{family}: {', '.join(names)}" for family, names in kinds_by_family().items())
        raise entry.error("kind", f"unknown kind {kind_name!r} (kinds: {families})")
    kind_class = get_kind(kind_name)
    allowed = COMMON_KEYS | kind_class.allowed_keys()
    for key in data:
        if not isinstance(key, str) or key not in allowed:
            match = closest(str(key), allowed)
            own = ", ".join(sorted(kind_class.allowed_keys())) or "none"
            said = f"did you mean `{match}`?" if match is not None else f"its parameters: {own}"
            raise entry.error(str(key), f"unknown key for kind {kind_name} ({said})")

    kind = kind_class.build(entry, ctx)
    trigger = _parse_trigger(entry, names)

    duration_s = (
        entry.number("duration_s", low=0.0, high=MAX_TIME_S, low_inclusive=False)
        if "duration_s" in data
        else None
    )
    until = _condition(entry, "until", names) if "until" in data else None

    ramp_s = entry.number("ramp_s", 0.0, low=0.0, high=MAX_TIME_S)
    if ramp_s > 0.0 and not kind_class.RAMPABLE:
        raise entry.error("ramp_s", f"kind {kind_name} has no magnitude to ramp")

    repeat = None
    if "repeat" in data:
        repeat_entry = EntrySection(data["repeat"], where, f"{label}: repeat")
        repeat_entry.check_keys({"count", "period_s"}, required={"count", "period_s"})
        repeat = Repeat(
            count=repeat_entry.integer("count", low=1, high=1_000_000),
            period_s=repeat_entry.number("period_s", low=0.0, high=MAX_TIME_S, low_inclusive=False),
        )
        if trigger.way == "on_bench":
            raise entry.error("repeat", "an on_bench entry repeats whenever the bench switches it on")
        if duration_s is None and until is None:
            raise entry.error("repeat", "a permanent fault cannot repeat: give duration_s or until")
        if duration_s is not None and repeat.period_s <= duration_s:
            raise entry.error(
                "repeat", f"period_s {repeat.period_s:g} must be longer than duration_s {duration_s:g}"
            )

    bench_value = False
    if "bench_value" in data:
        value = data["bench_value"]
        if not isinstance(value, bool):
            raise entry.error("bench_value", f"must be true or false, got {value!r}")
        if value and trigger.way != "on_bench":
            raise entry.error("bench_value", "needs an on_bench trigger (the FaultValue comes with it)")
        if value and kind.bench_param is None:
            raise entry.error("bench_value", f"kind {kind_name} has no magnitude a FaultValue could set")
        bench_value = value

    default_bit: int | None = trigger.fault_id if trigger.way == "on_bench" else index
    if default_bit is not None and default_bit >= ACTIVE_FAULT_BITS:
        default_bit = None
    bit = default_bit
    if "bit" in data:
        bit = None if data["bit"] is None else entry.integer("bit", low=0, high=ACTIVE_FAULT_BITS - 1)

    description = data.get("description", "")
    if not isinstance(description, str):
        raise entry.error("description", "must be a string")

    _check_full_params(entry, kind, ctx)
    return FaultEntry(
        index=index,
        id=entry_id,
        label=label,
        kind_name=kind_name,
        kind=kind,
        trigger=trigger,
        duration_s=duration_s,
        until=until,
        ramp_s=ramp_s,
        repeat=repeat,
        bit=bit,
        bench_value=bench_value,
        description=description,
    )


def _parse_trigger(entry: EntrySection, names: Collection[str]) -> Trigger:
    data = entry.data
    given = [key for key in TRIGGER_KEYS if key in data]
    if len(given) != 1:
        what = "give exactly one trigger of" if given else "missing trigger: give one of"
        raise entry.error(given[-1] if given else "at_s", f"{what} {', '.join(TRIGGER_KEYS)}")
    way = given[0]
    if "after_edge" in data and way != "after":
        raise entry.error("after_edge", "belongs to an after trigger")
    if "delay_s" in data and way == "at_s":
        raise entry.error("delay_s", "an at_s trigger has its own time: add the delay to at_s")
    delay_s = entry.number("delay_s", 0.0, low=0.0, high=MAX_TIME_S)
    if way == "at_s":
        return Trigger("at_s", at_s=entry.number("at_s", low=0.0, high=MAX_TIME_S))
    if way == "when":
        return Trigger("when", when=_condition(entry, "when", names), delay_s=delay_s)
    if way == "after":
        other = data["after"]
        if not isinstance(other, str) or not other:
            raise entry.error("after", f"must be the id of another entry, got {other!r}")
        edge = entry.string("after_edge", "start", choices=("start", "end"))
        return Trigger("after", after=other, after_edge=edge, delay_s=delay_s)
    fault_id = entry.integer("on_bench", low=0, high=MAX_FAULT_ID)
    return Trigger("on_bench", fault_id=fault_id, delay_s=delay_s)


def _check_full_params(entry: EntrySection, kind: FaultKind, ctx: BuildContext) -> None:
    """A plant fault at full magnitude must leave a sound parameter set."""
    if HOOK_PARAMS not in kind.hooks:
        return
    base = ctx.base_params
    values = kind.full_params(base)
    if not values:
        return
    try:
        params = dataclasses.replace(base, **values)
    except (TypeError, ValueError) as err:
        raise entry.error("target", f"cannot change the parameters: {err}") from None
    for name, what in params.problems():
        raise entry.error("target", f"at full magnitude {name} {what}")


def _check_after(entries: list[FaultEntry], where: str) -> None:
    ids = {entry.id: entry for entry in entries}
    for entry in entries:
        if entry.trigger.way != "after":
            continue
        other = entry.trigger.after
        if other == entry.id:
            raise ConfigError(where, f"{entry.label}: after: an entry cannot follow itself")
        if other not in ids:
            known = ", ".join(sorted(ids)) or "none"
            raise ConfigError(where, f"{entry.label}: after: no entry has the id {other!r} (ids: {known})")
    # A cycle of after triggers would never start: refuse it.
    for entry in entries:
        chain = [entry.id]
        current = entry
        while current.trigger.way == "after":
            current = ids[current.trigger.after]
            if current.id in chain:
                cycle = " -> ".join([*chain[chain.index(current.id) :], current.id])
                raise ConfigError(where, f"{entry.label}: after: the after triggers form a cycle ({cycle})")
            chain.append(current.id)
