"""``FaultInjector``: a fault script as the plant loop's ``FrameHooks``; ``load_fault_script`` and
``parse_fault_script`` build one from a file or from data.

Each frame, the first hook the loop calls (``on_rx_frames``; ``on_readings`` in a batch run) moves
the schedule to the frame's time ``t``, in this order:

1. active entries end: ``duration_s`` is over, or their ``until`` holds (from the frame after the
   start);
2. ``when`` triggers that have not fired are evaluated (on the values described in
   ``hil_plant.faults.script``);
3. entries whose start is due start: fired triggers plus their delay, repeat occurrences, and,
   transitively within the same frame, ``after`` entries of those that started or ended.

A FaultTrigger frame (``on_bench_fault``) starts or ends its entries at once, in the frame that
decoded it. Then every hook applies the active entries of its family in script order: sensor
kinds on the readings, actuator kinds on the commands, plant kinds on the parameters (composed on
the config's set; a new set only when a value changed), bus kinds on the frames.

Visibility: every start, end, skip and problem is an event with the plant time (``events()``, the
``fault_events`` of the run's summary); ``active_fault_bits()`` has the ``bit`` of every active
entry set. Nothing here raises into the loop: a kind that fails is counted, recorded once per entry
in the events, and the frame goes on without it.

Determinism: every entry draws from its own generator, seeded by ``(script seed, entry index)``
when the run starts (``on_start``), so adding an entry does not change another's random sequence,
and the same script, seed and inputs give the same frames in simulated time.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import can
import numpy as np

from hil_plant.faults.base import (
    HOOK_COMMANDS,
    HOOK_PARAMS,
    HOOK_READINGS,
    HOOK_RX,
    HOOK_TX,
    STATUS_NAMES,
    FaultFrame,
)
from hil_plant.faults.script import FaultEntry, FaultScript, condition_names
from hil_plant.runtime.hooks import FrameHooks
from hil_plant.yaml_io import load_yaml

if TYPE_CHECKING:
    from hil_plant.config import PlantConfig
    from hil_plant.models.base import ModelParams

__all__ = ["FaultInjector", "load_fault_script", "parse_fault_script"]

#: Plant-time tolerance of every comparison with the frame grid (t = index * period).
TIME_EPS_S = 1.0e-9
MAX_EVENTS = 10_000
MAX_ERROR_EVENTS_PER_ENTRY = 5
_HOOKS = (HOOK_READINGS, HOOK_COMMANDS, HOOK_PARAMS, HOOK_RX, HOOK_TX)


@dataclasses.dataclass
class _EntryState:
    """The run-time state of one entry."""

    entry: FaultEntry
    frame: FaultFrame
    active: bool = False
    fired: bool = False  # its trigger fired (at_s, when, after fire once)
    pending_s: float | None = None  # start due at this plant time
    pending_reason: str = ""
    next_repeat_s: float | None = None
    occurrences: int = 0  # starts and skipped repeats so far
    started_s: float = 0.0
    affected_at_start: int = 0
    errors: int = 0


class FaultInjector(FrameHooks):
    """The plant loop's hooks for one fault script (module docstring)."""

    def __init__(self, script: FaultScript) -> None:
        self.script = script
        self.config: PlantConfig = script.config
        self.base_params: ModelParams = script.config.params
        self.period_s = float(script.config.solver.frame_s)
        self.batch = False  # a batch run (``hil-plant simulate``): no bus, no bench
        self._states = [_EntryState(entry, FaultFrame()) for entry in script.entries]
        self._by_id = {state.entry.id: state for state in self._states}
        self._dependents: dict[str, list[_EntryState]] = {}
        for state in self._states:
            trigger = state.entry.trigger
            if trigger.way == "after":
                self._dependents.setdefault(trigger.after, []).append(state)
        self._when = [s for s in self._states if s.entry.trigger.way == "when"]
        self._bench: dict[int, list[_EntryState]] = {}
        for state in self._states:
            if state.entry.trigger.way == "on_bench":
                self._bench.setdefault(state.entry.trigger.fault_id, []).append(state)
        self._condition_names = condition_names(self.config)
        self._reset_run()

    # ------------------------------------------------------------------------------ run state

    def _reset_run(self) -> None:
        """Everything back to before the first frame (``on_start``): a run is repeatable."""
        self._events: list[dict[str, Any]] = []
        self._events_dropped = 0
        self.errors = 0
        self.bench_unknown = 0
        self._index = -1
        self._t_s = 0.0
        self._bits = 0
        self._active: dict[str, list[_EntryState]] = {hook: [] for hook in _HOOKS}
        self._released: dict[str, list[can.Message]] = {HOOK_RX: [], HOOK_TX: []}
        self._last_readings: dict[str, float] = {}
        self._last_commands: dict[str, float] = {}
        # The values conditions see: NaN until known (comparisons with NaN are false).
        self._values: dict[str, float] = dict.fromkeys(self._condition_names, math.nan)
        self._values.update(self.config.initial_inputs)
        self._values["t"] = 0.0
        self._params_values: dict[str, Any] = {}
        self._params: ModelParams = self.base_params
        seed = self.script.seed
        for state in self._states:
            state.frame = FaultFrame(
                period_s=self.period_s,
                rng=np.random.default_rng([seed, state.entry.index]),
                last_readings=self._last_readings,
                last_commands=self._last_commands,
            )
            state.active = state.fired = False
            state.pending_s = state.next_repeat_s = None
            state.pending_reason = ""
            state.occurrences = state.errors = 0
            state.entry.kind.affected = 0
            state.entry.kind.reset()
            if state.entry.trigger.way == "at_s":
                state.fired = True
                state.pending_s = state.entry.trigger.at_s
                state.pending_reason = state.entry.trigger.describe()

    # ------------------------------------------------------------------------------ events

    def _record(self, state: _EntryState | None, t_s: float, event: str, reason: str, **extra: Any) -> None:
        if len(self._events) >= MAX_EVENTS:
            self._events_dropped += 1
            return
        record: dict[str, Any] = {"t_s": round(t_s, 9), "event": event}
        if state is not None:
            entry = state.entry
            record.update({"id": entry.id, "kind": entry.kind_name, "target": entry.target})
            if self.batch and entry.kind.needs_bus:
                record["applied"] = False
        record["reason"] = reason
        record.update(extra)
        self._events.append(record)

    def _problem(self, state: _EntryState | None, what: str, err: BaseException | str) -> None:
        self.errors += 1
        text = err if isinstance(err, str) else f"{type(err).__name__}: {err}"
        if state is None:
            self._record(None, self._t_s, "error", f"{what}: {text}")
            return
        state.errors += 1
        if state.errors <= MAX_ERROR_EVENTS_PER_ENTRY:
            self._record(state, self._t_s, "error", f"{what}: {text}", count=state.errors)

    def events(self) -> list[dict[str, Any]]:
        """Starts, ends, skips and problems with plant time; entries still active at the end."""
        events = list(self._events)
        for state in self._states:
            if state.active:
                entry = state.entry
                events.append(
                    {
                        "t_s": round(self._t_s, 9),
                        "event": "active",
                        "id": entry.id,
                        "kind": entry.kind_name,
                        "target": entry.target,
                        "reason": "still active at the last frame",
                        "affected": entry.kind.affected - state.affected_at_start,
                    }
                )
        if self._events_dropped:
            events.append(
                {"t_s": round(self._t_s, 9), "event": "dropped", "reason": f"{self._events_dropped} more"}
            )
        return events

    def active_fault_bits(self) -> int:
        return self._bits

    @property
    def active_ids(self) -> list[str]:
        return [state.entry.id for state in self._states if state.active]

    # ------------------------------------------------------------------------------ schedule

    def _begin(self, t_s: float) -> None:
        """Move the schedule to frame time ``t_s`` once per frame (whichever hook comes first)."""
        if t_s == self._t_s and self._index >= 0:
            return  # the frame's later hooks: the common case, kept cheap
        index = round(t_s / self.period_s)
        if index <= self._index:
            return
        self._index = index
        self._t_s = t_s
        values = self._values
        values["t"] = t_s
        for state in self._states:
            if state.active:
                self._update_frame(state, t_s, index)
                if self._should_end(state, t_s):
                    continue
        for state in self._when:
            if state.fired or state.active or state.pending_s is not None:
                continue
            condition = state.entry.trigger.when
            try:
                holds = condition is not None and condition.evaluate(values)
            except Exception as err:  # a condition must never stop the frame
                self._problem(state, "when", err)
                continue
            if holds:
                self._fire(state, t_s, state.entry.trigger.describe())
        self._start_due(t_s, index)

    def _update_frame(self, state: _EntryState, t_s: float, index: int) -> None:
        frame = state.frame
        frame.t_s = t_s
        frame.index = index
        ramp_s = state.entry.ramp_s
        frame.level = 1.0 if ramp_s <= 0.0 else min(1.0, max(0.0, (t_s - state.started_s) / ramp_s))

    def _should_end(self, state: _EntryState, t_s: float) -> bool:
        entry = state.entry
        if entry.duration_s is not None and t_s + TIME_EPS_S >= state.started_s + entry.duration_s:
            self._end(state, t_s, f"duration_s {entry.duration_s:g}")
            return True
        if entry.until is not None and t_s > state.started_s + TIME_EPS_S:
            try:
                holds = entry.until.evaluate(self._values)
            except Exception as err:
                self._problem(state, "until", err)
                return False
            if holds:
                self._end(state, t_s, f"until: {entry.until}")
                return True
        return False

    def _fire(self, state: _EntryState, t_s: float, reason: str) -> None:
        state.fired = True
        state.pending_s = t_s + state.entry.trigger.delay_s
        state.pending_reason = reason
        if state.entry.trigger.delay_s > 0.0:
            self._record(state, t_s, "triggered", reason, starts_at_s=round(state.pending_s, 9))

    def _start_due(self, t_s: float, index: int) -> None:
        # Starts can make 'after' entries due in the same frame: repeat until nothing changes
        # (the after graph has no cycles, checked at load).
        changed = True
        while changed:
            changed = False
            for state in self._states:
                if state.pending_s is not None and t_s + TIME_EPS_S >= state.pending_s:
                    reason = state.pending_reason
                    state.pending_s = None
                    if not state.active:
                        self._start(state, t_s, index, reason)
                        changed = True
                if state.next_repeat_s is not None and t_s + TIME_EPS_S >= state.next_repeat_s:
                    repeat = state.entry.repeat
                    assert repeat is not None
                    due_s = state.next_repeat_s
                    number = state.occurrences + 1
                    if state.active:
                        state.occurrences += 1
                        state.next_repeat_s = (
                            due_s + repeat.period_s if state.occurrences < repeat.count else None
                        )
                        self._record(
                            state,
                            t_s,
                            "skipped",
                            f"repeat {number} of {repeat.count}: the previous one is still active",
                        )
                    else:
                        state.next_repeat_s = None
                        self._start(state, t_s, index, f"repeat {number} of {repeat.count}", due_s=due_s)
                    changed = True

    def _start(
        self, state: _EntryState, t_s: float, index: int, reason: str, due_s: float | None = None
    ) -> None:
        entry = state.entry
        kind = entry.kind
        state.active = True
        state.started_s = t_s
        state.occurrences += 1
        state.affected_at_start = kind.affected
        self._update_frame(state, t_s, index)
        state.frame.started_s = t_s
        try:
            kind.start(state.frame)
        except Exception as err:
            self._problem(state, "start", err)
        repeat = entry.repeat
        if repeat is not None and state.occurrences < repeat.count:
            # From the start that was due, so a repeat grid does not drift with the frame grid.
            state.next_repeat_s = (due_s if due_s is not None else t_s) + repeat.period_s
        self._refresh_active()
        extra: dict[str, Any] = {"occurrence": state.occurrences, "params": kind.describe()}
        if entry.bit is not None:
            extra["bit"] = entry.bit
        self._record(state, t_s, "start", reason, **extra)
        for dependent in self._dependents.get(entry.id, ()):
            if dependent.entry.trigger.after_edge == "start" and not dependent.fired:
                self._fire(dependent, t_s, dependent.entry.trigger.describe())

    def _end(self, state: _EntryState, t_s: float, reason: str) -> None:
        entry = state.entry
        kind = entry.kind
        state.active = False
        try:
            held = kind.stop()
        except Exception as err:
            self._problem(state, "stop", err)
            held = []
        if held:
            direction = HOOK_RX if HOOK_RX in kind.hooks else HOOK_TX
            self._released[direction].extend(held)
        self._refresh_active()
        self._record(
            state,
            t_s,
            "end",
            reason,
            active_s=round(t_s - state.started_s, 9),
            affected=kind.affected - state.affected_at_start,
        )
        for dependent in self._dependents.get(entry.id, ()):
            if dependent.entry.trigger.after_edge == "end" and not dependent.fired:
                self._fire(dependent, t_s, dependent.entry.trigger.describe())

    def _refresh_active(self) -> None:
        bits = 0
        active: dict[str, list[_EntryState]] = {hook: [] for hook in _HOOKS}
        for state in self._states:
            if not state.active:
                continue
            if state.entry.bit is not None:
                bits |= 1 << state.entry.bit
            for hook in state.entry.kind.hooks:
                active[hook].append(state)
        self._bits = bits
        self._active = active

    # ------------------------------------------------------------------------------ FrameHooks

    def on_start(self, config: PlantConfig, rate_hz: float) -> None:
        if config.rig.name != self.config.rig.name:
            self._reset_run()
            self._problem(
                None,
                "on_start",
                f"the script is for plant {self.config.rig.name}, the loop runs {config.rig.name}",
            )
            return
        missing = [e for e in self.config.effects if e not in config.effects]
        if missing:
            self._reset_run()
            self._problem(
                None,
                "on_start",
                f"the script switches on {', '.join(missing)}: the loop must run the script's config "
                "(FaultInjector.config), which has them attached",
            )
            return
        self.config = config
        self.base_params = config.params
        if rate_hz > 0 and math.isfinite(rate_hz):
            self.period_s = 1.0 / rate_hz
        self._reset_run()

    def on_reset(self, t_s: float) -> None:
        self._begin(t_s)
        for state in self._states:
            try:
                state.entry.kind.reset()
            except Exception as err:
                self._problem(state, "reset", err)
        self._released = {HOOK_RX: [], HOOK_TX: []}
        self._last_readings.clear()
        self._last_commands.clear()
        self._params_values = {}
        self._params = self.base_params
        self._record(None, t_s, "reset", "the test bench reset the plant; the schedule goes on")

    def on_rx_frames(self, t_s: float, frames: list[can.Message]) -> list[can.Message]:
        self._begin(t_s)
        released = self._released[HOOK_RX]
        if released:
            frames = [*released, *frames]
            self._released[HOOK_RX] = []
        for state in self._active[HOOK_RX]:
            try:
                frames = state.entry.kind.apply_rx(frames, state.frame)
            except Exception as err:
                self._problem(state, "rx", err)
        return frames

    def on_bench_fault(self, t_s: float, fault_id: int, on: bool, value: float) -> None:
        self._begin(t_s)
        states = self._bench.get(fault_id)
        if not states:
            self.bench_unknown += 1
            self._record(
                None,
                t_s,
                "bench_unknown",
                f"FaultTrigger FaultId {fault_id}: no entry has on_bench {fault_id}",
            )
            return
        index = self._index
        for state in states:
            entry = state.entry
            if on:
                if entry.bench_value:
                    problem = entry.kind.set_bench_value(value)
                    if problem is not None:
                        self._problem(
                            state,
                            "bench",
                            f"{problem}; keeping {entry.kind.values.get(entry.kind.bench_param or '')}",
                        )
                    elif state.active:
                        self._record(
                            state, t_s, "value", f"FaultValue {value:g}", params=entry.kind.describe()
                        )
                if not state.active and state.pending_s is None:
                    self._fire(state, t_s, f"bench FaultId {fault_id} on")
            elif state.active:
                self._end(state, t_s, f"bench FaultId {fault_id} off")
            elif state.pending_s is not None:
                state.pending_s = None
                self._record(
                    state, t_s, "cancelled", f"bench FaultId {fault_id} off before the delay ran out"
                )
        self._start_due(t_s, index)

    def on_commands(self, t_s: float, commands: dict[str, float]) -> dict[str, float]:
        self._begin(t_s)
        self._values.update(commands)
        for state in self._active[HOOK_COMMANDS]:
            try:
                state.entry.kind.apply_commands(commands, state.frame)
            except Exception as err:
                self._problem(state, "commands", err)
        last = self._last_commands
        last.clear()
        last.update(commands)
        return commands

    def on_params(self, t_s: float) -> ModelParams | None:
        self._begin(t_s)
        values: dict[str, Any] = {}
        base = self.base_params
        for state in self._active[HOOK_PARAMS]:
            try:
                state.entry.kind.apply_params(values, base, state.frame)
            except Exception as err:
                self._problem(state, "params", err)
        if values == self._params_values:
            return self._params
        if not values:
            params = base
        else:
            try:
                params = dataclasses.replace(base, **values)
                problems = params.problems()
            except Exception as err:
                self._problem(None, "params", err)
                return self._params
            if problems:
                name, what = problems[0]
                self._problem(None, "params", f"{name} {what}; keeping the last sound parameter set")
                return self._params
        self._params_values = values
        self._params = params
        return params

    def on_readings(self, t_s: float, readings: dict[str, float]) -> dict[str, float]:
        # The true values first: in a batch run this is the frame's first hook, and its
        # conditions must see the state at t.
        values = self._values
        for name in self.config.model.output_names:
            if name in readings:
                values[name] = readings[name]
        for name in STATUS_NAMES:
            if name in readings:
                values[name] = readings[name]
        self._begin(t_s)
        for state in self._active[HOOK_READINGS]:
            try:
                state.entry.kind.apply_readings(readings, state.frame)
            except Exception as err:
                self._problem(state, "readings", err)
        last = self._last_readings
        last.clear()
        last.update(readings)
        return readings

    def on_tx_frames(self, t_s: float, frames: list[can.Message]) -> list[can.Message]:
        self._begin(t_s)
        released = self._released[HOOK_TX]
        if released:
            frames = [*released, *frames]
            self._released[HOOK_TX] = []
        for state in self._active[HOOK_TX]:
            try:
                frames = state.entry.kind.apply_tx(frames, state.frame)
            except Exception as err:
                self._problem(state, "tx", err)
        return frames

    # ------------------------------------------------------------------------------ reporting

    def summary(self) -> dict[str, Any]:
        """JSON-ready: the script, its entries, the counters and the events."""
        return {
            "script": self.script.where,
            "seed": self.script.seed,
            "entries": [
                {
                    "id": entry.id,
                    "kind": entry.kind_name,
                    "family": entry.family,
                    "target": entry.target,
                    "trigger": entry.trigger.describe(),
                    "bit": entry.bit,
                }
                for entry in self.script.entries
            ],
            "errors": self.errors,
            "bench_unknown": self.bench_unknown,
            "events": self.events(),
        }


def parse_fault_script(data: Any, config: PlantConfig, where: str) -> FaultInjector:
    """The hooks of an inline script (an acceptance plan's step); ``where`` names it in errors."""
    return FaultInjector(FaultScript.from_data(data, config, where))


def load_fault_script(path: str | Path, config: PlantConfig) -> FaultInjector:
    """The hooks of a fault script file for ``config`` (``hil-plant run/simulate --faults F``)."""
    return parse_fault_script(load_yaml(path), config, str(path))
