"""A controller under test, the plant loop and a test bench, driven step by step and recorded.

``HilSession`` is what ``hil-plant accept`` and the pytest plugin's ``hil`` fixture both run::

    with HilSession("hst") as hil:                    # simulated time, in-process reference controller
        hil.setpoint(speed_rad_s=50).run(2.0)
        m = hil.metrics("speed_rad_s")                 # the response to the last setpoint step
        hil.load(load_resistance_Nsm5=6.0e10).run(1.0)
        d = hil.disturbance("speed_rad_s", band_pct=2)  # recovery after the load change

Two ways to run:

simulated time
    ``SimulatedClock``, python-can ``virtual`` buses on a private channel, the controller an
    in-process peer stepped by the plant loop after each frame (``controller="module:object"``):
    lockstep, never sleeping, the same frames every run.
real time
    ``WallClock`` on a real bus (``interface="socketcan", channel="vcan0"``); the controller is an
    external node on that bus (``controller=None``), or an in-process one stepped at the loop's rate.

The test bench is a peer of the loop with its own bus: it sends the setpoint message (``HstSetpoint``
/ ``CylSetpoint``) to the controller and the load message (``HstLoadSetpoint`` / ``CylLoadSetpoint``)
to the plant, cyclically at their ``GenMsgCycleTime`` and at once when a value jumps (a step, a
square wave's edge), so a step reaches the controller without waiting for the next cycle. A ramp
or a sine goes out at the cycle, as a staircase; the recorded setpoint is what was sent.

A controller object (``module:object``) is called as ``factory(plant, bus, signal_map=signal_map)``
and must return a peer: an object with ``step(t_s)`` or a callable of ``t_s``, run once per plant
frame (``hil_plant.controllers.ReferenceController`` is one). It must speak only the DBC: read the
plant's frames and the setpoint message from ``bus``, send its valve command on it.

Recording (``PlanHooks``) sits in the loop's hooks: every frame it keeps the commands the step
applied (after actuator faults and the safe state), the plant's true readings (before sensor faults:
the response is judged on what the plant did, not on what a faulted sensor said) and the status.
Fault scripts (``hil_plant.faults.parse_fault_script``) are attached at a step's start and run on
the step's clock: their ``at_s`` counts from the step, and they stay attached until the session
ends, so their entries should end (``duration_s``, ``until``) before later steps are judged.
"""

from __future__ import annotations

import dataclasses
import importlib
import itertools
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hil_plant.acceptance.metrics import (
    DisturbanceMetrics,
    ResponseMetrics,
    disturbance_metrics,
    response_metrics,
)
from hil_plant.errors import ConfigError
from hil_plant.runtime.hooks import FrameHooks
from hil_plant.suggest import hint

if TYPE_CHECKING:
    import can

    from hil_plant.bus.codec import FrameCodec
    from hil_plant.bus.signal_map import SignalMap
    from hil_plant.config import PlantConfig
    from hil_plant.models.base import ModelParams
    from hil_plant.runtime.loop import Peer, PlantLoop

__all__ = [
    "Bench",
    "HilSession",
    "PlanHooks",
    "Ramp",
    "SetpointProgram",
    "Sine",
    "Square",
    "Step",
    "Trace",
    "load_controller",
]

#: The controlled reading of each plant's reference loop and the setpoint signal that commands it.
REFERENCE_CONTROLLER = "hil_plant.controllers:ReferenceController"
STATUS_NAMES: tuple[str, ...] = ("plant_state", "rx_timeout", "active_faults", "overrun_count")
_EPS_S = 1e-9
_channel_numbers = itertools.count()

ControllerFactory = Callable[..., Any]


# ------------------------------------------------------------------------------------------------
# controllers


def load_controller(spec: str | ControllerFactory) -> ControllerFactory:
    """The controller factory ``module:object`` names (``reference``: the reference controller)."""
    if not isinstance(spec, str):
        return spec
    text = REFERENCE_CONTROLLER if spec == "reference" else spec
    module_name, _, attribute = text.partition(":")
    if not module_name or not attribute:
        raise ConfigError("--controller", f"{spec!r}: expected module:object, e.g. {REFERENCE_CONTROLLER}")
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise ConfigError("--controller", f"{spec!r}: cannot import {module_name}: {err}") from err
    target: Any = module
    for part in attribute.split("."):
        if not hasattr(target, part):
            raise ConfigError(
                "--controller", f"{spec!r}: {module_name} has no {attribute} ({_offer(target, part)})"
            )
        target = getattr(target, part)
    if not callable(target):
        raise ConfigError("--controller", f"{spec!r}: {attribute} is not callable")
    return target


def _offer(target: Any, name: str) -> str:
    """What to say for a misspelt factory: the one whose name starts with ``name`` (``HighGain``:
    ``HighGainController``), else the closest, among the callables ``target`` defines itself."""
    own = getattr(target, "__name__", None)
    offered = [
        n
        for n in dir(target)
        if not n.startswith("_")
        and callable(getattr(target, n))
        and getattr(getattr(target, n), "__module__", own) == own
    ]
    starting = [n for n in offered if n.lower().startswith(name.lower())]
    if len(starting) == 1:
        return f"did you mean `{starting[0]}`?"
    return hint(name, offered, "it defines")


def controller_peer(controller: Any) -> Peer:
    """The per-frame entry point of a controller object: its ``step`` or the object itself."""
    step = getattr(controller, "step", None)
    if callable(step):
        return step
    if callable(controller):
        return controller
    raise ConfigError("--controller", f"{type(controller).__name__} has no step(t_s) and is not callable")


# ------------------------------------------------------------------------------------------------
# setpoint programs


@dataclass(frozen=True)
class SetpointProgram:
    """A setpoint over a step's time ``t`` (s from the step's start); ``edge_s`` gives the instants
    where it jumps, sent at once."""

    def value(self, t_s: float, start: float) -> float:
        raise NotImplementedError

    def edge_s(self, index: int) -> float | None:
        """The ``index``-th instant the setpoint jumps (s from the start), None: no more."""
        return None

    def describe(self) -> str:
        raise NotImplementedError


@dataclass(frozen=True)
class Step(SetpointProgram):
    target: float

    def value(self, t_s: float, start: float) -> float:
        return self.target

    def edge_s(self, index: int) -> float | None:
        return 0.0 if index == 0 else None

    def describe(self) -> str:
        return f"step to {self.target:g}"


@dataclass(frozen=True)
class Ramp(SetpointProgram):
    """From the setpoint in force at the step's start to ``target`` over ``over_s``, then held."""

    target: float
    over_s: float

    def value(self, t_s: float, start: float) -> float:
        fraction = min(max(t_s / self.over_s, 0.0), 1.0)
        return start + (self.target - start) * fraction

    def describe(self) -> str:
        return f"ramp to {self.target:g} over {self.over_s:g} s"


@dataclass(frozen=True)
class Sine(SetpointProgram):
    """A sine of ``amplitude`` and ``period_s`` about the setpoint in force at the step's start,
    starting at its zero crossing (no jump); a tracking test, judged by its error, not by edges."""

    amplitude: float
    period_s: float

    def value(self, t_s: float, start: float) -> float:
        return start + self.amplitude * math.sin(2.0 * math.pi * t_s / self.period_s)

    def describe(self) -> str:
        return f"sine of amplitude {self.amplitude:g}, period {self.period_s:g} s"


@dataclass(frozen=True)
class Square(SetpointProgram):
    """``first`` for half a period from the step's start, then the other level, and so on."""

    low: float
    high: float
    period_s: float
    first: str = "high"

    def value(self, t_s: float, start: float) -> float:
        half = math.floor(t_s / (0.5 * self.period_s) + 1e-9)
        first_high = self.first == "high"
        return self.high if (half % 2 == 0) == first_high else self.low

    def edge_s(self, index: int) -> float | None:
        return index * 0.5 * self.period_s

    def describe(self) -> str:
        return f"square {self.low:g}/{self.high:g}, period {self.period_s:g} s"


# ------------------------------------------------------------------------------------------------
# test bench


class Bench:
    """The test bench peer: setpoint and load messages (module docstring)."""

    def __init__(self, bus: can.BusABC, signal_map: SignalMap, setpoint_name: str, load_names: Sequence[str]):
        from hil_plant.bus.codec import FrameCodec

        self.bus = bus
        self.setpoint_name = setpoint_name
        self.setpoint_message = self._message_of(signal_map, setpoint_name)
        self.load_messages: dict[str, tuple[str, ...]] = {}
        for name in load_names:
            message = self._message_of(signal_map, name)
            self.load_messages[message] = (*self.load_messages.get(message, ()), name)
        messages = [self.setpoint_message, *self.load_messages]
        self.codec: FrameCodec = FrameCodec(signal_map, tx_messages=messages, rx_messages=[])
        dbc = signal_map.dbc
        self.cycle_s = {
            name: (float(dbc.message(name).cycle_time or 0) or 100.0) / 1000.0 for name in messages
        }
        self.program: SetpointProgram | None = None
        self.program_start_s = 0.0
        self.program_from = 0.0
        self.program_duration_s = math.inf
        # The program's next jump in plant time (a square wave has no end: taken one at a time).
        self._edge_index = 0
        self._next_edge_s: float | None = None
        self._next_setpoint_s = 0.0
        self.setpoint_value: float | None = None
        self.setpoint_log: list[tuple[float, float]] = []  # (send time, value)
        self.load_values: dict[str, float] = {}
        self.load_log: list[tuple[float, dict[str, float]]] = []
        self._load_due: dict[str, float] = {}
        self._load_changed: set[str] = set()
        self.frames_sent = 0
        self.send_errors = 0
        self.drain_max_frames: int | None = None

    def receive_nothing(self) -> None:
        """Ask the bus to deliver no frames to the bench (a kernel filter on SocketCAN): on a real
        bus the bench would otherwise read, in Python, every frame of the plant and the
        controller, which a slow machine cannot afford at 1 kHz."""
        # An extended ID no message of the DBC uses, with every bit compared.
        self.bus.set_filters([{"can_id": 0x1FFFFFFF, "can_mask": 0x1FFFFFFF, "extended": True}])
        # Where the filter is only applied in software the frames still arrive: drain a few.
        self.drain_max_frames = 64

    @staticmethod
    def _message_of(signal_map: SignalMap, canonical_name: str) -> str:
        ref = signal_map.signals.get(canonical_name)
        if ref is None:
            raise ConfigError("bus.signals", f"the signal map carries no {canonical_name} for the test bench")
        return ref.message_name

    def set_setpoint(self, program: SetpointProgram, at_s: float, duration_s: float = math.inf) -> None:
        """Run ``program`` from plant time ``at_s``."""
        self.program = program
        self.program_start_s = at_s
        self.program_from = self.setpoint_value if self.setpoint_value is not None else 0.0
        self.program_duration_s = duration_s
        self._edge_index = 0
        first = program.edge_s(0)
        self._next_edge_s = None if first is None else at_s + first
        self._next_setpoint_s = at_s

    def set_load(self, values: Mapping[str, float], at_s: float) -> None:
        self.load_values.update(values)
        self.load_log.append((at_s, dict(values)))
        for message, names in self.load_messages.items():
            if any(name in values for name in names):
                self._load_changed.add(message)
                self._load_due[message] = at_s

    def _send(self, message_name: str, values: Mapping[str, float], t_s: float) -> bool:
        frame = self.codec.encode_message(message_name, values, timestamp=t_s)
        try:
            self.bus.send(frame, timeout=0.0)
        except Exception:  # a full queue or a bus error is counted: the plan's verdict will tell
            self.send_errors += 1
            return False
        self.frames_sent += 1
        return True

    def __call__(self, t_s: float) -> None:
        program = self.program
        if program is not None:
            edge_due = False
            while self._next_edge_s is not None and self._next_edge_s <= t_s + _EPS_S:
                edge_due = True
                self._edge_index += 1
                following = program.edge_s(self._edge_index)
                # After its duration a program holds its last value: no more jumps.
                if following is not None and following >= self.program_duration_s - _EPS_S:
                    following = None
                self._next_edge_s = None if following is None else self.program_start_s + following
            if edge_due or t_s + _EPS_S >= self._next_setpoint_s:
                elapsed_s = min(t_s - self.program_start_s, self.program_duration_s - 1e-6)
                value = program.value(elapsed_s, self.program_from)
                if self._send(self.setpoint_message, {self.setpoint_name: value}, t_s):
                    self.setpoint_value = value
                    self.setpoint_log.append((t_s, value))
                self._next_setpoint_s = t_s + self.cycle_s[self.setpoint_message]
        for message, names in self.load_messages.items():
            due = self._load_due.get(message)
            if due is None or t_s + _EPS_S < due:
                continue
            # The message carries every load signal: the ones never set keep the config's value.
            values = {name: self.load_values[name] for name in names if name in self.load_values}
            self._send(message, values, t_s)
            self._load_due[message] = t_s + self.cycle_s[message]
        # The bench reads nothing, but a bus without a kernel filter queues every frame for it:
        # drop what is there (at most drain_max_frames a frame) so that nothing piles up.
        drained = 0
        while (self.drain_max_frames is None or drained < self.drain_max_frames) and self.bus.recv(
            timeout=0.0
        ) is not None:
            drained += 1


# ------------------------------------------------------------------------------------------------
# recording


class Trace:
    """Everything recorded, one row per plant frame, as numpy columns by canonical name.

    ``time_s`` is the instant the readings describe (the end of the frame's step); commands and
    status columns belong to the frame's start, ``frame_time_s``; ``setpoint`` is the value the
    bench had sent before ``time_s``.
    """

    def __init__(self, columns: dict[str, np.ndarray]) -> None:
        self.columns = columns

    @property
    def time_s(self) -> np.ndarray:
        return self.columns["time_s"]

    @property
    def frame_time_s(self) -> np.ndarray:
        return self.columns["frame_time_s"]

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise KeyError(f"no recorded signal {name!r} (recorded: {', '.join(self.columns)})") from None

    def __contains__(self, name: object) -> bool:
        return name in self.columns

    def __len__(self) -> int:
        return int(self.time_s.size)

    def window(self, start_s: float, end_s: float) -> Trace:
        """The rows whose readings lie in ``[start_s, end_s]``."""
        keep = (self.time_s >= start_s - _EPS_S) & (self.time_s <= end_s + _EPS_S)
        return Trace({name: column[keep] for name, column in self.columns.items()})

    def write_csv(self, path: Path) -> None:
        names = list(self.columns)
        data = np.column_stack([self.columns[n] for n in names]) if names else np.zeros((0, 0))
        np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.9g")


@dataclass
class _AttachedScript:
    hooks: FrameHooks
    offset_s: float
    label: str
    started: bool = False


class PlanHooks(FrameHooks):
    """Recording plus the fault scripts of the plan's steps, each on its own clock."""

    def __init__(self, input_names: Sequence[str], output_names: Sequence[str], period_s: float) -> None:
        self.input_names = tuple(input_names)
        self.output_names = tuple(output_names)
        self.period_s = period_s
        self.scripts: list[_AttachedScript] = []
        self.errors = 0
        self.last_error: str | None = None
        self._config: PlantConfig | None = None
        self._rate_hz = 1.0 / period_s
        self._rows: list[tuple[float, ...]] = []
        self._commands: tuple[float, ...] = ()
        self._cache: tuple[int, dict[str, np.ndarray]] | None = None
        self._last_params: ModelParams | None = None

    def attach(self, hooks: FrameHooks, at_s: float, label: str) -> None:
        self.scripts.append(_AttachedScript(hooks, at_s, label))

    def _active(self, t_s: float) -> list[_AttachedScript]:
        active = []
        for script in self.scripts:
            if t_s + _EPS_S < script.offset_s:
                continue
            if not script.started:
                script.started = True
                if self._config is not None:
                    self._guard(script, "on_start", script.hooks.on_start, self._config, self._rate_hz)
            active.append(script)
        return active

    def _guard(self, script: _AttachedScript, name: str, fn: Callable[..., Any], *args: Any) -> Any:
        # One failing script must neither stop the others nor the recording.
        try:
            return fn(*args)
        except Exception as err:
            self.errors += 1
            self.last_error = f"{script.label}: {name}: {type(err).__name__}: {err}"
            return None

    def on_start(self, config: PlantConfig, rate_hz: float) -> None:
        self._config = config
        self._rate_hz = rate_hz
        self._last_params = config.params

    def on_reset(self, t_s: float) -> None:
        for script in self._active(t_s):
            self._guard(script, "on_reset", script.hooks.on_reset, t_s - script.offset_s)

    def on_rx_frames(self, t_s: float, frames: list[can.Message]) -> list[can.Message]:
        for script in self._active(t_s):
            result = self._guard(
                script, "on_rx_frames", script.hooks.on_rx_frames, t_s - script.offset_s, frames
            )
            if isinstance(result, list):
                frames = result
        return frames

    def on_bench_fault(self, t_s: float, fault_id: int, on: bool, value: float) -> None:
        for script in self._active(t_s):
            self._guard(
                script,
                "on_bench_fault",
                script.hooks.on_bench_fault,
                t_s - script.offset_s,
                fault_id,
                on,
                value,
            )

    def on_commands(self, t_s: float, commands: dict[str, float]) -> dict[str, float]:
        for script in self._active(t_s):
            result = self._guard(
                script, "on_commands", script.hooks.on_commands, t_s - script.offset_s, commands
            )
            if isinstance(result, dict):
                commands = result
        self._commands = tuple(float(commands.get(name, math.nan)) for name in self.input_names)
        return commands

    def on_params(self, t_s: float) -> ModelParams | None:
        # A script whose faults change parameters returns its set; the config's set from a script
        # that is idle must not undo another's (one script's parameter faults at a time).
        chosen: ModelParams | None = None
        base = self._config.params if self._config is not None else None
        for script in self._active(t_s):
            params = self._guard(script, "on_params", script.hooks.on_params, t_s - script.offset_s)
            if params is None:
                continue
            if chosen is None or params is not base:
                chosen = params
        return chosen

    def on_readings(self, t_s: float, readings: dict[str, float]) -> dict[str, float]:
        row = (
            t_s,
            *self._commands,
            *(float(readings.get(name, math.nan)) for name in self.output_names),
            *(float(readings.get(name, 0)) for name in STATUS_NAMES),
        )
        self._rows.append(row)
        for script in self._active(t_s):
            result = self._guard(
                script, "on_readings", script.hooks.on_readings, t_s - script.offset_s, readings
            )
            if isinstance(result, dict):
                readings = result
        return readings

    def on_tx_frames(self, t_s: float, frames: list[can.Message]) -> list[can.Message]:
        for script in self._active(t_s):
            result = self._guard(
                script, "on_tx_frames", script.hooks.on_tx_frames, t_s - script.offset_s, frames
            )
            if isinstance(result, list):
                frames = result
        return frames

    def active_fault_bits(self) -> int:
        bits = 0
        for script in self.scripts:
            if script.started:
                value = self._guard(script, "active_fault_bits", script.hooks.active_fault_bits)
                bits |= value if isinstance(value, int) else 0
        return bits

    def events(self) -> list[dict[str, Any]]:
        """The scripts' events, their times moved from the step's clock to the plant's."""
        merged: list[dict[str, Any]] = []
        for script in self.scripts:
            events = self._guard(script, "events", script.hooks.events)
            for event in events if isinstance(events, list) else []:
                moved = dict(event)
                if isinstance(moved.get("t_s"), int | float):
                    moved["t_s"] = round(float(moved["t_s"]) + script.offset_s, 9)
                moved["step"] = script.label
                merged.append(moved)
        merged.sort(key=lambda e: float(e.get("t_s", 0.0)))
        return merged

    def columns(self) -> dict[str, np.ndarray]:
        """The recording as columns (cached until the next frame)."""
        count = len(self._rows)
        if self._cache is not None and self._cache[0] == count:
            return self._cache[1]
        names = ("frame_time_s", *self.input_names, *self.output_names, *STATUS_NAMES)
        data = np.asarray(self._rows, dtype=np.float64) if count else np.zeros((0, len(names)))
        columns = {name: data[:, i] for i, name in enumerate(names)}
        columns["time_s"] = columns["frame_time_s"] + self.period_s
        self._cache = (count, columns)
        return columns


# ------------------------------------------------------------------------------------------------
# the session


class HilSession:
    """Plant loop + controller under test + test bench + recording (module docstring)."""

    def __init__(
        self,
        config: PlantConfig | str | Path = "hst",
        *,
        controller: str | ControllerFactory | None = "reference",
        simulated_time: bool = True,
        interface: str = "virtual",
        channel: str | None = None,
        bitrate: int | None = None,
        signal: str | None = None,
        rx_timeout_cycles: int | None = None,
        log_dir: str | Path | None = None,
        log_options: Mapping[str, Any] | None = None,
        peers: Sequence[Peer] = (),
    ) -> None:
        from hil_plant.bus.open_bus import BusConfig, open_bus
        from hil_plant.config import load_config, resolve_config
        from hil_plant.runtime.clock import Clock, SimulatedClock, WallClock
        from hil_plant.runtime.loop import PlantLoop, csv_header
        from hil_plant.runtime.recorder import RunRecorder
        from hil_plant.runtime.settings import LoopSettings, default_channel

        if not isinstance(config, str | Path):
            self.config = config
        else:
            self.config = load_config(resolve_config(str(config)))
        model = self.config.model
        self.plant = self.config.rig.name
        rig = self.config.rig
        self.signal = signal or rig.acceptance_signal
        if self.signal not in model.output_names:
            raise ConfigError("signal", f"{self.signal!r} is not a reading of plant {self.plant}")
        setpoint_name = rig.setpoint_of(self.signal)
        if setpoint_name is None:
            raise ConfigError("signal", f"no setpoint message commands {self.signal!r}")
        self.setpoint_name = setpoint_name
        if simulated_time and interface != "virtual":
            raise ConfigError(
                "--interface", "simulated time needs the virtual bus (a real bus runs on wall time)"
            )
        if simulated_time and controller is None:
            raise ConfigError("--controller", "simulated time needs an in-process controller")
        self.simulated_time = simulated_time
        settings = LoopSettings.from_config(self.config)
        if simulated_time:
            # A private channel: sessions side by side never hear each other.
            channel = f"hil_plant_accept_{os.getpid()}_{next(_channel_numbers)}"
        elif channel is None:
            channel = default_channel(interface)
            if channel is None:
                raise ConfigError("--channel", f"interface {interface} needs a channel")
        self.interface = interface
        self.channel = channel
        self.bus_config = BusConfig(
            interface=interface,
            channel=channel,
            bitrate=bitrate if bitrate is not None else settings.bus.bitrate,
            options=settings.bus.options if interface == settings.bus.interface else {},
        )
        self.settings = dataclasses.replace(
            settings, bus=self.bus_config, rx_timeout_cycles=rx_timeout_cycles or settings.rx_timeout_cycles
        )
        signal_map = self.settings.signal_map
        self.period_s = self.config.solver.frame_s
        self.hooks = PlanHooks(model.input_names, model.output_names, self.period_s)
        self._buses: list[can.BusABC] = []
        self.closed = False
        self.summary_: dict[str, Any] | None = None
        try:
            plant_bus = self._open(open_bus)
            self.controller: Any = None
            peer_list: list[Peer] = []
            if controller is not None:
                factory = load_controller(controller)
                try:
                    self.controller = factory(self.plant, self._open(open_bus), signal_map=signal_map)
                except (TypeError, ValueError) as err:
                    raise ConfigError("--controller", f"cannot build the controller: {err}") from err
                peer_list.append(controller_peer(self.controller))
            # The loads are the commands the test bench sends to the plant (not the controller's).
            load_names = [
                name
                for name in model.input_names
                if name in signal_map.signals
                and signal_map.signals[name].role == "commands"
                and "TestBench" in signal_map.dbc.message(signal_map.signals[name].message_name).senders
            ]
            self.bench = Bench(self._open(open_bus), signal_map, self.setpoint_name, load_names)
            if not simulated_time and interface != "virtual":
                self.bench.receive_nothing()
            peer_list.append(self.bench)
            peer_list.extend(peers)
            clock: Clock = SimulatedClock() if simulated_time else WallClock()
            recorder = (
                RunRecorder(log_dir, csv_header(model), channel=str(channel), **(log_options or {}))
                if log_dir is not None or (log_options or {}).get("frames_path")
                else None
            )
            self.loop: PlantLoop = PlantLoop(
                self.config, plant_bus, clock, settings=self.settings, hooks=self.hooks, peers=peer_list,
                recorder=recorder,
            )  # fmt: skip
        except BaseException:
            self._shutdown_buses()
            raise
        self.frames = 0
        #: Every ``metrics`` / ``disturbance`` asked for, for the pytest plugin's report.
        self.metrics_log: list[dict[str, Any]] = []

    def _open(self, open_bus: Callable[[Any], can.BusABC]) -> can.BusABC:
        bus = open_bus(self.bus_config)
        self._buses.append(bus)
        return bus

    def _shutdown_buses(self) -> None:
        from hil_plant.bus.open_bus import shutdown_quietly

        for bus in self._buses:
            # A bus that went away cannot be shut down twice; the others still must be.
            shutdown_quietly(bus)
        self._buses.clear()

    # -------------------------------------------------------------------------- time

    @property
    def now_s(self) -> float:
        """Plant time of the next frame."""
        return self.loop.time_s + self.period_s if self.frames else 0.0

    def _setpoint_name(self, named: Mapping[str, float]) -> float:
        if len(named) != 1:
            raise TypeError(f"give one setpoint, e.g. setpoint({self.signal}=...)")
        ((name, value),) = named.items()
        if name not in (self.signal, self.setpoint_name):
            raise TypeError(f"plant {self.plant} takes a setpoint for {self.signal}, not {name}")
        return float(value)

    # -------------------------------------------------------------------------- bench actions

    def setpoint(self, value: float | None = None, **named: float) -> HilSession:
        """A setpoint step from the next frame: ``setpoint(50)`` or ``setpoint(speed_rad_s=50)``."""
        target = float(value) if value is not None else self._setpoint_name(named)
        return self.program(Step(target))

    def ramp(self, to: float, over_s: float) -> HilSession:
        return self.program(Ramp(float(to), float(over_s)))

    def square(self, low: float, high: float, period_s: float, duration_s: float = math.inf) -> HilSession:
        return self.program(Square(float(low), float(high), float(period_s)), duration_s)

    def sine(self, amplitude: float, period_s: float, duration_s: float = math.inf) -> HilSession:
        return self.program(Sine(float(amplitude), float(period_s)), duration_s)

    def program(self, program: SetpointProgram, duration_s: float = math.inf) -> HilSession:
        self.bench.set_setpoint(program, self.now_s, duration_s)
        return self

    def load(self, **values: float) -> HilSession:
        """Load setpoints from the next frame: ``load_resistance_Nsm5`` (hst); ``load_mass_kg``,
        ``load_force_N`` (cylinder)."""
        unknown = [n for n in values if not any(n in names for names in self.bench.load_messages.values())]
        if unknown:
            known = sorted(n for names in self.bench.load_messages.values() for n in names)
            raise TypeError(
                f"{', '.join(unknown)}: not a load of plant {self.plant} (loads: {', '.join(known)})"
            )
        self.bench.set_load({k: float(v) for k, v in values.items()}, self.now_s)
        return self

    def faults(self, script: Any, where: str = "faults", label: str | None = None) -> HilSession:
        """Attach a fault script from the next frame, on its own clock (0 = now): a path, or the
        script's YAML data (a mapping with ``faults``, or a list of entries)."""
        hooks = fault_hooks(script, self.config, where)
        needed = [e for e in getattr(hooks, "config", self.config).effects if e not in self.config.effects]
        if needed:
            # the run's model is built at the start: an effect a step switches on is attached there
            raise ConfigError(
                where, f"attach {', '.join(needed)} for the whole run first (a plan's effects: [...])"
            )
        self.hooks.attach(hooks, self.now_s, label or where)
        return self

    def run(self, duration_s: float) -> HilSession:
        """Run ``duration_s`` of plant time (wall time too, in real time)."""
        self.frames += self.loop.run(duration_s=duration_s)
        return self

    # -------------------------------------------------------------------------- results

    @property
    def trace(self) -> Trace:
        columns = dict(self.hooks.columns())
        columns["setpoint"] = self.setpoint_series(columns["time_s"])
        return Trace(columns)

    def setpoint_series(self, time_s: np.ndarray) -> np.ndarray:
        """The setpoint the bench had sent before each instant (NaN before the first)."""
        log = self.bench.setpoint_log
        if not log:
            return np.full_like(time_s, math.nan)
        sent_s = np.array([t for t, _ in log])
        values = np.array([v for _, v in log])
        index = np.searchsorted(sent_s, time_s - _EPS_S, side="left") - 1
        return np.where(index >= 0, values[np.maximum(index, 0)], math.nan)

    def last_edge_s(self) -> float:
        """When the bench last sent a setpoint that differed from the one before."""
        log = self.bench.setpoint_log
        for (t1, v1), (_, v0) in zip(reversed(log), reversed(log[:-1]), strict=False):
            if v1 != v0:
                return t1
        return log[0][0] if log else 0.0

    def metrics(
        self, signal: str | None = None, *, band_pct: float = 2.0, since_s: float | None = None
    ) -> ResponseMetrics:
        """The step response of ``signal`` to the last setpoint step (or from ``since_s``) until now."""
        name = signal or self.signal
        trace = self.trace
        step_at = self.last_edge_s() if since_s is None else since_s
        setpoint = trace["setpoint"]
        after = trace.time_s >= step_at
        target = float(setpoint[after][-1]) if np.any(after) else math.nan
        metrics = response_metrics(
            trace.time_s, trace[name], step_at, target, setpoint=setpoint, band_pct=band_pct
        )
        self._log_metrics("step response", name, step_at, metrics)
        return metrics

    def disturbance(
        self,
        signal: str | None = None,
        *,
        band: float | None = None,
        band_pct: float = 2.0,
        since_s: float | None = None,
    ) -> DisturbanceMetrics:
        """Recovery of ``signal`` from the last load change (or from ``since_s``) until now; the band
        is ``band`` in the signal's unit, else ``band_pct`` % of the setpoint."""
        name = signal or self.signal
        trace = self.trace
        event = (
            since_s if since_s is not None else (self.bench.load_log[-1][0] if self.bench.load_log else 0.0)
        )
        setpoint = trace["setpoint"]
        if band is None:
            after = trace.time_s >= event
            reference = float(np.nanmax(np.abs(setpoint[after]))) if np.any(after) else math.nan
            band = band_pct / 100.0 * reference
        metrics = disturbance_metrics(trace.time_s, trace[name], setpoint, event, band)
        self._log_metrics("recovery", name, event, metrics)
        return metrics

    def _log_metrics(self, kind: str, signal: str, at_s: float, metrics: Any) -> None:
        values = {k: float(v) for k, v in dataclasses.asdict(metrics).items() if isinstance(v, int | float)}
        self.metrics_log.append({"kind": kind, "signal": signal, "at_s": round(at_s, 9), "values": values})

    def summary(self) -> dict[str, Any]:
        if self.summary_ is not None:
            return self.summary_
        summary = self.loop.summary()
        summary["bench"] = {
            **summary.get("bench", {}),
            "setpoint_frames": len(self.bench.setpoint_log),
            "frames_sent": self.bench.frames_sent,
            "send_errors": self.bench.send_errors,
        }
        summary["recording_errors"] = self.hooks.errors
        return summary

    def close(self) -> dict[str, Any]:
        if not self.closed:
            self.closed = True
            try:
                self.summary_ = self.loop.close()
                self.summary_["recording_errors"] = self.hooks.errors
            finally:
                self._shutdown_buses()
        return self.summary_ or {}

    def __enter__(self) -> HilSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


FAULTS_MISSING = "fault steps need hil_plant.faults.parse_fault_script (not in this build)"


def fault_hooks(script: Any, config: PlantConfig, where: str) -> FrameHooks:
    """The hooks of a fault script, through ``hil_plant.faults``: a path, or inline YAML data."""
    try:
        faults = importlib.import_module("hil_plant.faults")
    except ImportError as err:
        raise ConfigError(where, FAULTS_MISSING) from err
    if isinstance(script, str | Path):
        loader = getattr(faults, "load_fault_script", None)
        if loader is None:
            raise ConfigError(where, FAULTS_MISSING)
        hooks = loader(script, config)
    else:
        parser = getattr(faults, "parse_fault_script", None)
        if parser is None:
            raise ConfigError(where, FAULTS_MISSING)
        hooks = parser(script, config, where)
    if not isinstance(hooks, FrameHooks):
        raise ConfigError(where, f"the fault script gave {type(hooks).__name__}, not FrameHooks")
    return hooks
