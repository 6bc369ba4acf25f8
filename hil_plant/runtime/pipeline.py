"""The frame pipeline of the plant loop: rx -> decode -> supervise -> hooks -> step -> encode -> tx.

One call of ``FramePipeline.frame`` is one loop frame (``hil_plant.runtime.loop`` has the whole
sequence and the timing rules): the frames the bus link received are decoded (the newest valid
value of every command wins, load setpoints go to the load inputs, PlantControl and FaultTrigger go
to the state machine and the hooks), the RX supervision and the state machine say what the frame
reports, the hooks see the commands and parameters, the solver advances the model one frame, the
readings (model outputs + status) go through the hooks, and the messages due in this frame by
``GenMsgCycleTime`` are encoded and handed to the bus link.

It holds the model's state: ``x`` (the state), the step's inputs and the commands as last
received. A non-finite state is rolled back to the last finite one and the state machine enters
Fault; a non-finite reading is never encoded. After an overrun ``catch_up_to`` integrates the
skipped frames with the inputs held, at most ``max_catch_up_frames`` at once (the rest is lost
plant time, counted).
"""

from __future__ import annotations

import math
from typing import Any

import can
import numpy as np

from hil_plant.bus.codec import PlantCodec
from hil_plant.bus.plant_maps import PLANT_STATE_FAULT
from hil_plant.bus.schedule import TxSchedule
from hil_plant.config import PlantConfig
from hil_plant.models.base import FloatArray, ModelParams
from hil_plant.runtime.clock import Clock
from hil_plant.runtime.hooks import FrameHooks
from hil_plant.runtime.link import BusLink
from hil_plant.runtime.plant_state import PlantStateMachine
from hil_plant.runtime.problems import LoopProblems
from hil_plant.runtime.recorder import RunRecorder
from hil_plant.runtime.scheduler import FixedRateScheduler, Frame
from hil_plant.runtime.settings import LoopSettings
from hil_plant.solver.simulate import Solver, steady_state

__all__ = ["FRAME_HOOKS", "FramePipeline"]

_OVERRUN_COUNT_MAX = 0xFFFF  # PlantStatus.OverrunCount is 16 bits and saturates
_ACTIVE_FAULTS_MASK = 0xFFFFFF  # PlantStatus.ActiveFaults is 24 bits
#: The per-frame hooks of ``FrameHooks``: only those a hooks object overrides are called.
FRAME_HOOKS = (
    "on_rx_frames",
    "on_commands",
    "on_params",
    "on_readings",
    "on_tx_frames",
    "active_fault_bits",
)


class FramePipeline:
    """One plant frame from the frames received to the frames sent (module docstring).

    Parameters
    ----------
    config : PlantConfig
        The plant: its model, parameters, initial inputs and solver settings.
    settings : LoopSettings
        The ``bus`` section: the signal map and the safe values of the supervised commands.
    codec : PlantCodec
        Decodes the commands and encodes the readings (shared with the bus link).
    scheduler : FixedRateScheduler
        The loop's deadlines: its period is the frame, its overrun count goes into the status.
    clock : Clock
        Stamps the frames of the frame log.
    states : PlantStateMachine
        The state the frame reports; told of valid commands, bench commands and a non-finite state.
    link : BusLink
        Receives and sends the frames; counts the accepted frames of each message.
    problems : LoopProblems
        Where hook errors and non-finite commands are counted.
    hooks : FrameHooks
        The hook points of each frame (fault injection).
    recorder : RunRecorder, optional
        When set, the frame's CSV row and frames are kept for the loop to log after the deadline.
    initial_state : array of float, optional
        The model's state at frame 0; default: the equilibrium of the config's initial inputs.
    max_catch_up_s : float
        The longest stall whose skipped frames one frame integrates (>= 0).
    """

    def __init__(
        self,
        config: PlantConfig,
        settings: LoopSettings,
        codec: PlantCodec,
        scheduler: FixedRateScheduler,
        clock: Clock,
        states: PlantStateMachine,
        link: BusLink,
        problems: LoopProblems,
        *,
        hooks: FrameHooks,
        recorder: RunRecorder | None,
        initial_state: FloatArray | None,
        max_catch_up_s: float,
    ) -> None:
        self.config = config
        self.model = model = config.model
        self.codec = codec
        self.scheduler = scheduler
        self.clock = clock
        self.states = states
        self.link = link
        self.problems = problems
        self._call_hook = problems.call_hook
        self.hooks = hooks  # property: see _hooked
        self.recorder = recorder

        self.period_s = scheduler.period_ns / 1e9
        if not max_catch_up_s >= 0:
            raise ValueError(f"max_catch_up_s must be >= 0, got {max_catch_up_s!r}")
        # Skipped frames integrated in one frame at most; beyond, plant time is lost (counted).
        self.max_catch_up_frames = round(max_catch_up_s / self.period_s)
        solver_settings = config.solver
        self.solver = Solver(
            model,
            config.params,
            solver_settings.frame_s,
            solver_settings.substeps,
            solver_settings.refresh_jacobian,
        )
        self._applied_params: ModelParams = config.params
        self._plan_tx(settings)
        self._plan_rx(settings)
        self._start_state(initial_state)

        # The grid: the next frame's index, the last frame's plant time, the frame log's stamps.
        self.next_index = 0
        self.time_s = 0.0
        self._stamp_origin_s = 0.0
        self._start_ns = 0
        self.catch_up_frames = 0
        self.lost_frames = 0
        # Frames of the current frame, logged after its deadline-critical part.
        self._log_rx: list[can.Message] = []
        self._log_tx: list[can.Message] = []
        self._log_row: tuple[float, ...] | None = None

    def _plan_tx(self, settings: LoopSettings) -> None:
        """What is sent when: the messages' cycles on the frame grid, and which carry the status."""
        codec = self.codec
        self.schedule = TxSchedule(codec.tx_cycle_times_ms(), 1e9 / self.scheduler.period_ns)
        self._max_period_frames = max(
            (math.ceil(p) for p in self.schedule.periods_frames.values()), default=1
        )
        self._status_messages = tuple(
            name
            for name in codec.tx_message_names
            if any(
                ref.canonical_name == "plant_state" for ref in settings.signal_map.signals_of_message(name)
            )
        )

    def _plan_rx(self, settings: LoopSettings) -> None:
        """Per received message: which model inputs it carries, and what else it means; the model's
        input limits and the supervised commands' safe values."""
        model = self.model
        signal_map = settings.signal_map
        input_index = {name: i for i, name in enumerate(model.input_names)}
        message_inputs: dict[str, tuple[tuple[str, int], ...]] = {}
        self._bench_control_messages: set[str] = set()
        self._fault_trigger_messages: set[str] = set()
        for name in self.codec.rx_message_names:
            canonical = [ref.canonical_name for ref in signal_map.signals_of_message(name)]
            message_inputs[name] = tuple((c, input_index[c]) for c in canonical if c in input_index)
            if "bench_command" in canonical:
                self._bench_control_messages.add(name)
            if "fault_id" in canonical:
                self._fault_trigger_messages.add(name)
        # What an accepted frame of each message does: (inputs it carries, supervised, bench
        # control or fault trigger), looked up once per frame instead of three set tests.
        self._rx_actions: dict[str, tuple[tuple[tuple[str, int], ...], bool, bool]] = {
            name: (
                inputs,
                self.states.supervisor.supervises(name),
                name in self._bench_control_messages or name in self._fault_trigger_messages,
            )
            for name, inputs in message_inputs.items()
        }
        self._input_limits = tuple(model.input_limits)
        self._safe_inputs = tuple(
            (input_index[name], name, value) for name, value in settings.safe_values.items()
        )

    def _start_state(self, initial_state: FloatArray | None) -> None:
        """The plant at frame 0: the equilibrium of the config's initial inputs unless a state is
        given, the commands as initially held, the readings there."""
        config, model = self.config, self.model
        self._initial_inputs = model.input_vector(config.initial_inputs)
        if initial_state is None:
            initial_state = steady_state(
                model,
                config.params,
                self._initial_inputs,
                frame_s=config.solver.frame_s,
                substeps=config.solver.substeps,
            )
        self._x0 = np.array(initial_state, dtype=np.float64)
        if self._x0.shape != (model.n_states,) or not np.all(np.isfinite(self._x0)):
            raise ValueError(f"initial_state must be {model.n_states} finite numbers")
        self.x = self._x0.copy()
        self._x_good = self._x0.copy()
        self._u = self._initial_inputs.copy()
        # The commands as last received (or initial); the step's inputs are these after the safe
        # state and the hooks.
        self._held_inputs: list[float] = [float(v) for v in self._initial_inputs]
        self._readings_now: list[float] = self.solver.readings(self.x, self._u).tolist()
        self.last_readings: dict[str, float] = {}

    @property
    def hooks(self) -> FrameHooks:
        return self._hooks

    @hooks.setter
    def hooks(self, hooks: FrameHooks) -> None:
        self._hooks = hooks
        # Per-frame hooks the layer overrides: the others are not called at all, which saves the
        # dicts and calls they would cost in every frame of a run without fault injection.
        self._hooked = frozenset(
            name for name in FRAME_HOOKS if getattr(type(hooks), name, None) is not getattr(FrameHooks, name)
        )

    def anchor(self, start_ns: int, stamp_origin_s: float) -> None:
        """Frame 0 is at ``start_ns`` on the clock; the frame log's stamps count from
        ``stamp_origin_s`` there."""
        self._start_ns = start_ns
        self._stamp_origin_s = stamp_origin_s

    # ------------------------------------------------------------------------------ one frame

    def _stamp(self) -> float:
        return self._stamp_origin_s + (self.clock.now_ns() - self._start_ns) * 1e-9

    def catch_up_to(self, index: int) -> None:
        """Integrate with the held inputs up to plant time ``index * period`` (at most
        ``max_catch_up_frames`` of it; the rest is lost plant time, counted)."""
        missing = index - self.next_index
        if missing <= 0 or self.states.state == PLANT_STATE_FAULT or self.states.paused:
            self.next_index = max(self.next_index, index)
            return
        if missing > self.max_catch_up_frames:
            self.lost_frames += missing - self.max_catch_up_frames
            missing = self.max_catch_up_frames
        self._step_frames(missing, (index - missing) * self.period_s)
        self.catch_up_frames += missing
        self.next_index = index
        if self.states.state != PLANT_STATE_FAULT:
            self._readings_now = self.solver.readings(self.x, self._u).tolist()

    def _step_frames(self, count: int, t_s: float) -> bool:
        """``count`` solver frames with the current inputs; Fault (rolled back) if non-finite."""
        x = self.x
        np.copyto(self._x_good, x)
        step = self.solver.step
        for done in range(count):
            if not step(x, self._u):
                np.copyto(x, self._x_good)
                self.states.enter_fault(
                    t_s,
                    f"the model state became non-finite in the step from t = "
                    f"{t_s + done * self.period_s:.6f} s",
                )
                return False
            if count > 1:
                np.copyto(self._x_good, x)
        return True

    def frame(self, frame: Frame) -> None:
        """Frame ``frame.index``: RX, decode, supervise, commands, step, readings, TX.

        Each stage below is one method called once per frame; the frame's hooks and the set of
        those overridden are read once here and passed on.
        """
        index = frame.index
        t_s = index * self.period_s
        self.time_s = t_s
        hooks = self._hooks
        hooked_names = self._hooked
        states = self.states

        if frame.skipped_frames:
            self.catch_up_to(index)
        self._decode(self._receive(t_s, hooks, hooked_names), index, t_s, hooks)

        # Supervision and the state this frame reports.
        timed_out = states.supervisor.check(index)
        states.update_state(timed_out, t_s)
        self._set_inputs(t_s, timed_out or self.link.bus_down, hooks, hooked_names)

        if self.recorder is not None:
            # Formatted and written after the deadline-critical part (housekeeping).
            self._log_row = (
                t_s,
                *self._u.tolist(),
                *self._readings_now,
                states.state,
                int(timed_out),
                self._active_fault_bits(),
                self._overrun_count(),
            )

        # Step.
        stepping = states.state != PLANT_STATE_FAULT and not states.paused
        if stepping and self._step_frames(1, t_s):
            self._readings_now = self.solver.readings(self.x, self._u).tolist()

        readings = self._readings(t_s, timed_out, hooks, hooked_names)
        self._transmit(self._due_messages(index, frame.skipped_frames), readings, t_s, hooks, hooked_names)

    def _receive(self, t_s: float, hooks: FrameHooks, hooked_names: frozenset[str]) -> list[can.Message]:
        """RX: everything waiting, never blocking, stamped for the frame log; then what the
        ``on_rx_frames`` hook makes of it."""
        received = self.link.receive()
        if received and self.recorder is not None:
            stamp = self._stamp()
            for message in received:
                message.timestamp = stamp
            self._log_rx = received
        if "on_rx_frames" in hooked_names:
            frames = self._call_hook("on_rx_frames", hooks.on_rx_frames, t_s, received)
            if frames is not None:
                return frames
        return received

    def _decode(self, frames: list[can.Message], index: int, t_s: float, hooks: FrameHooks) -> None:
        """Decode: the newest valid value of each command wins; supervised messages, bench commands
        and fault triggers are told to the state machine and the hooks."""
        codec = self.codec
        values = codec.received
        held = self._held_inputs
        rx_accepted = self.link.rx_accepted
        rx_actions = self._rx_actions
        states = self.states
        supervisor = states.supervisor
        for message in frames:
            name = codec.decode(message)
            if name is None:
                continue
            rx_accepted[name] += 1
            inputs, supervised, bench_or_fault = rx_actions[name]
            for canonical, position in inputs:
                held[position] = values[canonical]
            if supervised:
                supervisor.valid(name, index)
                states.command_seen = True
            if not bench_or_fault:
                continue
            if name in self._bench_control_messages:
                states.bench_control(int(values["bench_command"]), index, t_s)
            if name in self._fault_trigger_messages:
                states.bench_faults += 1
                self._call_hook(
                    "on_bench_fault",
                    hooks.on_bench_fault,
                    t_s,
                    int(values["fault_id"]),
                    bool(values["fault_on"]),
                    float(values["fault_value"]),
                )

    def _set_inputs(self, t_s: float, safe: bool, hooks: FrameHooks, hooked_names: frozenset[str]) -> None:
        """The step's inputs: the held commands, the safe values while ``safe``, the
        ``on_commands`` hook, the model's limits; then the parameters of the ``on_params`` hook."""
        u = self._u
        held = self._held_inputs
        if "on_commands" in hooked_names:
            commands = dict(zip(self.model.input_names, held, strict=True))
            if safe:
                for _, name, safe_value in self._safe_inputs:
                    commands[name] = safe_value
            hooked = self._call_hook("on_commands", hooks.on_commands, t_s, commands)
            if isinstance(hooked, dict):
                commands = hooked
            for position, (name, (low, high)) in enumerate(
                zip(self.model.input_names, self._input_limits, strict=True)
            ):
                value = commands.get(name)
                if value is None:
                    continue
                value = float(value)
                if not math.isfinite(value):
                    self.problems.non_finite_commands += 1
                    continue
                u[position] = low if value < low else high if value > high else value
        else:
            # No hook: the decoded values are finite and inside their DBC range already; only the
            # model's own limits remain to apply.
            for position, (low, high) in enumerate(self._input_limits):
                value = held[position]
                u[position] = low if value < low else high if value > high else value
            if safe:
                for position, _, safe_value in self._safe_inputs:
                    u[position] = safe_value
        if "on_params" in hooked_names:
            params = self._call_hook("on_params", hooks.on_params, t_s)
            if params is not None and params is not self._applied_params:
                self.solver.set_params(params)
                self._applied_params = params

    def _readings(
        self, t_s: float, timed_out: bool, hooks: FrameHooks, hooked_names: frozenset[str]
    ) -> dict[str, float]:
        """The frame's readings: the model's outputs and the status, through the ``on_readings``
        hook; a non-finite one puts the plant in Fault. Kept as ``last_readings``."""
        states = self.states
        readings = dict(zip(self.model.output_names, self._readings_now, strict=True))
        readings["plant_state"] = states.state
        readings["rx_timeout"] = int(timed_out)
        readings["overrun_count"] = self._overrun_count()
        readings["active_faults"] = self._active_fault_bits()
        if "on_readings" in hooked_names:
            hooked = self._call_hook("on_readings", hooks.on_readings, t_s, readings)
            if isinstance(hooked, dict):
                readings = hooked
        # A sum of finite numbers is finite (unless beyond 1e308, itself a reason to stop): one
        # check for the model's readings; a hook may have touched any value, so then each one.
        if states.state != PLANT_STATE_FAULT and (
            "on_readings" in hooked_names or not math.isfinite(sum(self._readings_now))
        ):
            for name, value in readings.items():
                if not math.isfinite(value):
                    states.enter_fault(t_s, f"reading {name} became non-finite ({value!r})")
                    readings["plant_state"] = states.state
                    break
        self.last_readings = readings
        return readings

    def _transmit(
        self,
        due: tuple[str, ...],
        readings: dict[str, float],
        t_s: float,
        hooks: FrameHooks,
        hooked_names: frozenset[str],
    ) -> None:
        """TX: the messages ``due`` encoded from ``readings`` (in Fault only the status), through
        the ``on_tx_frames`` hook, handed to the bus link."""
        states = self.states
        if states.state == PLANT_STATE_FAULT:
            due = tuple(name for name in due if name in self._status_messages)
            if due:
                # Only the status goes out: every value it carries is a finite integer.
                readings = {
                    "plant_state": states.state,
                    "rx_timeout": readings.get("rx_timeout", 0),
                    "overrun_count": self._overrun_count(),
                    "active_faults": self._active_fault_bits(),
                }
        tx_hooked = "on_tx_frames" in hooked_names
        if not due:
            if tx_hooked:
                self._call_hook("on_tx_frames", hooks.on_tx_frames, t_s, [])
            return
        recorder = self.recorder
        stamp = self._stamp() if recorder is not None else t_s
        encoded = self.codec.encode(readings, due, stamp)
        to_send = encoded
        if tx_hooked:
            to_send = self._call_hook("on_tx_frames", hooks.on_tx_frames, t_s, encoded)
            if to_send is None:
                to_send = encoded
        sent = self.link.send(to_send)
        if recorder is not None:
            self._log_tx = sent

    def _due_messages(self, index: int, skipped: int) -> tuple[str, ...]:
        schedule = self.schedule
        if not skipped:
            return schedule.due(index)
        # Messages due in the skipped frames go out now, once each: a slow message (status every
        # 20 ms) must not vanish because its frame was skipped.
        first = index - min(skipped, self._max_period_frames)
        names: list[str] = []
        for k in range(first, index + 1):
            for name in schedule.due(k):
                if name not in names:
                    names.append(name)
        return tuple(names)

    def flush_frame_log(self, recorder: RunRecorder) -> None:
        """Write the frame's CSV row and frames, kept during its deadline-critical part."""
        if self._log_row is not None:
            recorder.row(self._log_row)
            self._log_row = None
        if self._log_rx:
            recorder.frames(self._log_rx)
            self._log_rx = []
        if self._log_tx:
            recorder.frames(self._log_tx)
            self._log_tx = []

    def _overrun_count(self) -> int:
        return min(self.scheduler.stats.overruns, _OVERRUN_COUNT_MAX)

    def _active_fault_bits(self) -> int:
        if "active_fault_bits" not in self._hooked:
            return 0
        bits = self._call_hook("active_fault_bits", self.hooks.active_fault_bits)
        if not isinstance(bits, int):
            return 0
        return bits & _ACTIVE_FAULTS_MASK

    # ------------------------------------------------------------------------------ state

    def apply_safe_inputs(self) -> None:
        """The supervised commands to their safe values now (the bus is lost)."""
        for position, _, safe_value in self._safe_inputs:
            self._u[position] = safe_value  # at once: a stop runs no further frame

    def reset(self, index: int, t_s: float) -> None:
        """Back to the config's initial state, inputs and parameters (a bench reset in frame
        ``index``); then the hooks' ``on_reset``."""
        np.copyto(self.x, self._x0)
        self._held_inputs[:] = [float(v) for v in self._initial_inputs]
        np.copyto(self._u, self._initial_inputs)
        if self._applied_params is not self.config.params:
            self.solver.set_params(self.config.params)
            self._applied_params = self.config.params
        self._readings_now = self.solver.readings(self.x, self._u).tolist()
        # The command frames decoded after the reset in this drain still count: only older
        # sequences are forgotten.
        self.codec.reset_sequences()
        self._call_hook("on_reset", self.hooks.on_reset, t_s)

    # ------------------------------------------------------------------------------ reporting

    @property
    def commands(self) -> dict[str, float]:
        """The inputs the last step applied."""
        return dict(zip(self.model.input_names, self._u.tolist(), strict=True))

    def catch_up_summary(self) -> dict[str, Any]:
        """The pipeline's part of the summary's ``timing``: frames caught up and lost."""
        return {
            "catch_up_frames": self.catch_up_frames,
            "lost_frames": self.lost_frames,
            "max_catch_up_frames": self.max_catch_up_frames,
        }

    def final_summary(self) -> dict[str, Any]:
        """The summary's ``final``: the commands the last step applied and the readings sent."""
        return {
            "commands": self.commands,
            "readings": {k: _json_number(v) for k, v in self.last_readings.items()},
        }


def _json_number(value: float) -> float | int | None:
    """JSON has no NaN or infinity: those become null; integers (status values) stay integers."""
    if isinstance(value, int):
        return value
    number = float(value)
    return number if math.isfinite(number) else None
