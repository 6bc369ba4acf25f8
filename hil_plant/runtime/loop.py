"""The plant loop: CAN in, one model frame, CAN out, on a fixed grid of absolute deadlines.

Frame ``k`` starts at its deadline ``start + k * period`` (``FixedRateScheduler``) and runs::

    catch up     after an overrun that skipped s deadlines: s steps with the inputs held so far,
                 so the model is at plant time k * period again (the frames skipped are not sent).
                 At most max_catch_up_s (0.1 s) is integrated at once: a machine too slow to run
                 the model in real time would otherwise spiral into ever longer frames (each
                 catch-up longer than the time it makes up) and fall silent on the bus for
                 seconds. Beyond that the plant time is lost, counted (lost_frames) and reported:
                 the plant then runs slower than wall time instead of not at all.
    RX           drain the bus without blocking (recv(timeout=0) until None) -> on_rx_frames;
                 with bus.rx_filter: plant_ids (the default) the bus passes only the IDs the plant
                 receives (set before the first drain of each bus: the kernel filters on SocketCAN,
                 hil_plant's virtual bus in Python and counts; a bus that could only filter by
                 python-can's generic software filter gets none), so other traffic never costs a
                 frame its time; the summary's bus.rx_filter says what was kept away and
                 bus.rx_rate each command's accepted rate against its DBC cycle (over_rate: a flood)
    decode       every frame through PlantCodec (E2E, length, range checks; counted, never raised);
                 the newest valid value of every command wins; load setpoints go to the load
                 inputs; PlantControl acts on a change of Command (run / pause / reset);
                 FaultTrigger -> on_bench_fault
    supervise    RxTimeoutSupervisor: no valid controller command for rx_timeout_cycles command
                 cycles -> the supervised commands take their safe values (valve 0), state Safe,
                 RxTimeout flag; the first valid command again -> Running
    commands     on_commands(t, commands) -> the inputs of the step; on_params(t) -> parameters
    step         the solver advances the model one frame; a non-finite state is rolled back to the
                 last finite one and the loop enters Fault (it says why): readings stop, only the
                 status goes out, until the test bench resets the plant
    readings     model outputs + status (plant_state, rx_timeout, overrun_count, active_faults)
                 -> on_readings; a non-finite reading is never encoded (Fault as well)
    TX           encode the messages due in this frame by GenMsgCycleTime (TxSchedule; after an
                 overrun, those due in the skipped frames too) -> on_tx_frames -> bus.send each
                 (send errors counted)
    (deadline)   scheduler.frame_done(): the frame's compute time ends here
    peers        in-process peers (a reference controller on its own virtual Bus) step at t
    housekeeping frame log, signals CSV and the live status line, in the frame's slack

The step integrates [k, k + 1) * period with the commands decoded in frame k, so the readings sent
in frame k are the state at (k + 1) * period: a command reaches the readings within one frame's
compute time, not one frame later. The signals CSV keeps the plant-time layout of ``hil-plant
simulate`` instead (row k: commands applied from k * period, readings at k * period).

State machine (``PlantStatus.State``): Init until the first valid command, Running, Safe while a
command is overdue, Paused (model frozen, readings still sent) after a bench Pause until Run, Fault
after a non-finite state until a bench Reset. Precedence: Fault > Paused > Safe > Running > Init.

Nothing raised in the loop stops it: a hook, a peer, the bus or the log folder that fails is
counted and reported in the summary.

Bus lost: every bus call has failed for ``bus.loss_timeout_s`` (1 s; ``ip link del``, a USB adapter
pulled). From then until the bus is back the supervised commands take their safe values and the
state is Safe (reason "bus lost"; the DBC's State has no value of its own for it, and nothing
reaches the bus anyway), each loss and each return is an event (plant time, reason) in the
summary's ``bus.events`` and ``state_changes``, and ``notify`` gets one line. Then, by
``bus.on_loss``:

    stop         the loop stops (``hil-plant run`` exits 3)
    continue     (the default) the same bus is called every frame as before, failures counted; the
                 first call that works again ends the loss ("bus back")
    reconnect    the lost bus is shut down and no longer called (nothing is received; what is due is
                 encoded and counted in ``tx_unsent``); after ``reconnect.initial_backoff_s`` the
                 bus is opened anew, after each failed open (counted) the wait grows by ``factor``
                 up to ``max_backoff_s``; ``max_attempts`` failed opens of one loss (0: no limit)
                 stop the loop. Attempts are due by the loop's clock and checked once a frame after
                 its deadline; on the wall clock the open runs in a thread of its own
                 (``hil_plant.runtime.reconnect``), so a slow or hanging open never holds the loop up;
                 in simulated time it runs in the frame. A bus that opens replaces the lost one
                 ("bus reconnected"), and the loop goes on as usual: the RX supervision recovers on
                 the first valid command.

With a ``SimulatedClock`` and in-process peers the loop runs in lockstep, never sleeps, and gives
the same frame log for the same inputs.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import can
import numpy as np

from hil_plant.bus.codec import PlantCodec
from hil_plant.bus.plant_maps import (
    BENCH_COMMAND_PAUSE,
    BENCH_COMMAND_RESET,
    BENCH_COMMAND_RUN,
    PLANT_STATE_FAULT,
    PLANT_STATE_INIT,
    PLANT_STATE_PAUSED,
    PLANT_STATE_RUNNING,
    PLANT_STATE_SAFE,
)
from hil_plant.bus.rx_filter import filter_place, interface_counters, receive_filters
from hil_plant.bus.schedule import TxSchedule
from hil_plant.config import PlantConfig
from hil_plant.models.base import FloatArray, ModelParams, PlantModel
from hil_plant.runtime.clock import Clock, WallClock
from hil_plant.runtime.hooks import FrameHooks
from hil_plant.runtime.reconnect import BusFactory, BusOpening, shutdown_quietly
from hil_plant.runtime.recorder import RunRecorder
from hil_plant.runtime.scheduler import FixedRateScheduler, Frame
from hil_plant.runtime.settings import LoopSettings, describe_bus
from hil_plant.runtime.stats import DurationHistogram
from hil_plant.runtime.status import StatusLine, format_fields
from hil_plant.runtime.supervision import RxTimeoutSupervisor
from hil_plant.solver.simulate import Solver, steady_state

__all__ = ["STATE_NAMES", "STATUS_COLUMNS", "Peer", "PlantLoop", "csv_header"]

#: A peer stepped once per frame after the plant's TX, with the frame's time in s.
Peer = Callable[[float], object]

STATE_NAMES: dict[int, str] = {
    PLANT_STATE_INIT: "Init",
    PLANT_STATE_RUNNING: "Running",
    PLANT_STATE_PAUSED: "Paused",
    PLANT_STATE_SAFE: "Safe",
    PLANT_STATE_FAULT: "Fault",
}

#: Extra columns of the signals CSV after the readings.
STATUS_COLUMNS: tuple[str, ...] = ("plant_state", "rx_timeout", "active_faults", "overrun_count")

_OVERRUN_COUNT_MAX = 0xFFFF  # PlantStatus.OverrunCount is 16 bits and saturates
_ACTIVE_FAULTS_MASK = 0xFFFFFF  # PlantStatus.ActiveFaults is 24 bits
_MAX_STATE_CHANGES = 1000  # kept for the summary; later ones are only counted
_BUS_ERRORS = (can.CanError, OSError, ValueError, TypeError)
_FRAME_HOOKS = (
    "on_rx_frames",
    "on_commands",
    "on_params",
    "on_readings",
    "on_tx_frames",
    "active_fault_bits",
)
#: A received message accepted at more than this times its DBC cycle rate is reported over rate.
_OVER_RATE_FACTOR = 1.5
#: Longest stall whose skipped frames one frame integrates (module docstring, "catch up").
DEFAULT_MAX_CATCH_UP_S = 0.1


class _DetachedBus(can.BusABC):
    """Stands in for a lost bus while ``on_loss: reconnect`` waits: receives nothing (the loop
    sends nothing to it, see ``PlantLoop.bus_offline``)."""

    def __init__(self) -> None:
        super().__init__(channel="detached")

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        raise can.CanOperationError("the bus is lost; reconnecting")

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return None, False


class PlantLoop:
    """The real-time plant loop of one plant config on one CAN bus (module docstring)."""

    def __init__(
        self,
        config: PlantConfig,
        bus: can.BusABC,
        clock: Clock | None = None,
        *,
        settings: LoopSettings | None = None,
        hooks: FrameHooks | None = None,
        peers: Sequence[Peer] = (),
        recorder: RunRecorder | None = None,
        status_line: StatusLine | None = None,
        initial_state: FloatArray | None = None,
        max_catch_up_s: float = DEFAULT_MAX_CATCH_UP_S,
        bus_factory: BusFactory | None = None,
        threaded_open: bool | None = None,
        notify: Callable[[str], object] | None = None,
    ) -> None:
        self.config = config
        self.model = model = config.model
        self.settings = settings if settings is not None else LoopSettings.from_config(config)
        self.bus = bus
        self.clock: Clock = clock if clock is not None else WallClock()
        self.hooks = hooks if hooks is not None else FrameHooks()  # property: see _hooked
        self.peers: list[Peer] = list(peers)
        self.recorder = recorder
        self.status_line = status_line

        solver_settings = config.solver
        self.period_ns = round(solver_settings.frame_s * 1e9)
        self.period_s = self.period_ns / 1e9
        self.rate_hz = 1e9 / self.period_ns
        self.scheduler = FixedRateScheduler(self.period_ns, self.clock)
        if not max_catch_up_s >= 0:
            raise ValueError(f"max_catch_up_s must be >= 0, got {max_catch_up_s!r}")
        # Skipped frames integrated in one frame at most; beyond, plant time is lost (counted).
        self.max_catch_up_frames = round(max_catch_up_s / self.period_s)
        self.solver = Solver(
            model,
            config.params,
            solver_settings.frame_s,
            solver_settings.substeps,
            solver_settings.refresh_jacobian,
        )
        self._applied_params: ModelParams = config.params

        signal_map = self.settings.signal_map
        self.codec = PlantCodec(signal_map)
        self.schedule = TxSchedule(self.codec.tx_cycle_times_ms(), self.rate_hz)
        self._max_period_frames = max(
            (math.ceil(p) for p in self.schedule.periods_frames.values()), default=1
        )
        command_cycles = {
            name: float(signal_map.dbc.message(name).cycle_time or 0) or None
            for name in self.settings.supervised_messages
        }
        self.supervisor = RxTimeoutSupervisor.for_messages(
            command_cycles, self.settings.rx_timeout_cycles, self.rate_hz
        )
        self._status_messages = tuple(
            name
            for name in self.codec.tx_message_names
            if any(ref.canonical_name == "plant_state" for ref in signal_map.signals_of_message(name))
        )

        # Per received message: which model inputs it carries, and what else it means.
        input_index = {name: i for i, name in enumerate(model.input_names)}
        self._message_inputs: dict[str, tuple[tuple[str, int], ...]] = {}
        self._bench_control_messages: set[str] = set()
        self._fault_trigger_messages: set[str] = set()
        for name in self.codec.rx_message_names:
            canonical = [ref.canonical_name for ref in signal_map.signals_of_message(name)]
            self._message_inputs[name] = tuple((c, input_index[c]) for c in canonical if c in input_index)
            if "bench_command" in canonical:
                self._bench_control_messages.add(name)
            if "fault_id" in canonical:
                self._fault_trigger_messages.add(name)
        # What an accepted frame of each message does: (inputs it carries, supervised, bench
        # control or fault trigger), looked up once per frame instead of three set tests.
        self._rx_actions: dict[str, tuple[tuple[tuple[str, int], ...], bool, bool]] = {
            name: (
                inputs,
                self.supervisor.supervises(name),
                name in self._bench_control_messages or name in self._fault_trigger_messages,
            )
            for name, inputs in self._message_inputs.items()
        }
        self._input_limits = tuple(model.input_limits)
        self._safe_inputs = tuple(
            (input_index[name], name, value) for name, value in self.settings.safe_values.items()
        )

        # Plant state: the equilibrium of the config's initial inputs unless one is given.
        self._initial_inputs = model.input_vector(config.initial_inputs)
        if initial_state is None:
            initial_state = steady_state(
                model,
                config.params,
                self._initial_inputs,
                frame_s=solver_settings.frame_s,
                substeps=solver_settings.substeps,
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

        # Loop state
        self.state = PLANT_STATE_INIT
        self._command_seen = False
        self._paused = False
        self.fault_reason: str | None = None
        self._last_bench_command: int | None = None
        self._stop = False
        self._started = False
        self._next_index = 0
        self._stamp_origin_s = 0.0
        self._start_ns = 0
        self._wall_started_s = 0.0
        self._last_index = -1
        self.time_s = 0.0

        # Statistics beyond the scheduler's
        self.housekeeping = DurationHistogram()
        self.rx_frames = 0
        self.rx_errors = 0
        self.tx_frames = 0
        self.tx_errors = 0
        # Since when every bus call has failed (None: the last one worked); see _check_bus_loss.
        self._bus_failing_since_ns: int | None = None
        self._bus_loss_ns = round(self.settings.loss_timeout_s * 1e9)
        self.bus_lost_reason: str | None = None
        # Bus-loss state (module docstring, "Bus lost"): lost now, the events, the reconnection.
        self.bus_down = False
        self.bus_offline = False  # reconnect: the lost bus is detached, nothing is sent
        self.bus_losses = 0
        self.bus_recoveries = 0
        self.reconnect_attempts = 0
        self.failed_opens = 0
        self.last_open_error: str | None = None
        self.reconnect_gave_up = False
        self.tx_unsent = 0
        self.bus_events: list[dict[str, Any]] = []
        self._bus_down_since_s = 0.0
        self.bus_down_s = 0.0
        self._failed_opens_this_loss = 0
        self._reconnect_due_ns = 0
        self._opening: BusOpening | None = None
        self.open_s_max = 0.0
        self.bus_factory = bus_factory
        self._threaded_open = (
            threaded_open if threaded_open is not None else isinstance(self.clock, WallClock)
        )
        self.notify = notify
        self.tx_dropped_by_hooks = 0
        self.catch_up_frames = 0
        self.lost_frames = 0
        self.safe_entries = 0
        self.fault_entries = 0
        self.resets = 0
        self.bench_commands = 0
        self.bench_faults = 0
        self.non_finite_commands = 0
        self.hook_errors: dict[str, int] = {}
        self.peer_errors = 0
        self.internal_errors = 0
        self.last_error: str | None = None
        self.state_changes: list[dict[str, Any]] = []
        self.state_changes_total = 0
        self._last_readings: dict[str, float] = {}
        self._status_frames = 0
        self._status_wall_s = 0.0
        self._status_text_fn = self.status_text
        # Frames of the current frame, logged after its deadline-critical part.
        self._log_rx: list[can.Message] = []
        self._log_tx: list[can.Message] = []
        self._log_row: tuple[float, ...] | None = None

        # Receive filter (settings.rx_filter; hil_plant.bus.rx_filter): set on each bus the loop
        # reads from, before its first drain; what it keeps away is counted where the bus can.
        self._rx_filters = (
            receive_filters(frame_id for frame_id, _ in self.codec.rx_frame_ids().values())
            if self.settings.rx_filter == "plant_ids"
            else None
        )
        self._filtered_bus: can.BusABC | None = None
        self._filtered_before = 0
        self._rx_filter_where: str | None = None
        self.rx_filter_errors = 0
        self._interface_at_start: dict[str, int] | None = None
        # Accepted frames per received message: the over-rate of a flood shows against the DBC.
        self._rx_accepted: dict[str, int] = dict.fromkeys(self.codec.rx_message_names, 0)
        self._rx_cycle_ms = {
            name: float(signal_map.dbc.message(name).cycle_time or 0) or None
            for name in self.codec.rx_message_names
        }

    # ------------------------------------------------------------------------------ control

    @property
    def hooks(self) -> FrameHooks:
        return self._hooks

    @hooks.setter
    def hooks(self, hooks: FrameHooks) -> None:
        self._hooks = hooks
        # Per-frame hooks the layer overrides: the others are not called at all, which saves the
        # dicts and calls they would cost in every frame of a run without fault injection.
        self._hooked = frozenset(
            name for name in _FRAME_HOOKS if getattr(type(hooks), name, None) is not getattr(FrameHooks, name)
        )

    def request_stop(self) -> None:
        """Stop before the next frame. Safe from a signal handler: it only sets flags."""
        self._stop = True
        self.scheduler.request_stop()

    @property
    def stop_requested(self) -> bool:
        return self._stop

    @property
    def state_name(self) -> str:
        return STATE_NAMES.get(self.state, str(self.state))

    def csv_header(self) -> tuple[str, ...]:
        """Columns of the signals CSV: time_s, the inputs, the readings, the status."""
        return csv_header(self.model)

    def start(self, start_ns: int | None = None) -> None:
        """Anchor the grid (frame 0 at ``start_ns``, default now) and tell the hooks."""
        if self._started:
            return
        self._started = True
        self._call_hook("on_start", self.hooks.on_start, self.config, self.rate_hz)
        self.scheduler.start(start_ns)
        start = self.scheduler.start_ns
        self._start_ns = start if start is not None else self.clock.now_ns()
        # The frame log carries Unix time on the wall clock (candump's habit) and plain seconds
        # since the start on any other clock, so a simulated run's log is reproducible.
        self._stamp_origin_s = time.time() if isinstance(self.clock, WallClock) else 0.0
        self._wall_started_s = time.monotonic()
        if self.settings.bus.interface == "socketcan":
            self._interface_at_start = interface_counters(self.settings.bus.channel)
        self._status_wall_s = self._wall_started_s
        if self.status_line is not None:
            self.status_line.restart()

    def run(
        self,
        duration_s: float | None = None,
        max_frames: int | None = None,
        start_ns: int | None = None,
    ) -> int:
        """Run frames until ``duration_s`` more of plant time, ``max_frames`` frames or a stop
        request; the number of frames run. A later call continues on the same grid."""
        self.start(start_ns)
        end_index: int | None = None
        if duration_s is not None:
            end_index = self._next_index + max(0, round(duration_s / self.period_s))
        scheduler = self.scheduler
        frames_run = 0
        while not self._stop:
            if end_index is not None and self._next_index >= end_index:
                break
            if max_frames is not None and frames_run >= max_frames:
                break
            frame = scheduler.wait()
            if end_index is not None and frame.index >= end_index:
                # An overrun jumped past the end: the frames up to it were integrated as skipped
                # frames would have been, nothing is sent.
                self._catch_up_to(end_index)
                scheduler.frame_done()
                break
            try:
                self._frame(frame)
            except Exception as err:  # the loop must outlive any bug in one frame
                self.internal_errors += 1
                self.last_error = f"frame {frame.index}: {type(err).__name__}: {err}"
            scheduler.frame_done()
            self._after_frame(frame)
            self._check_bus_loss(frame.index * self.period_s)
            self._next_index = frame.index + 1
            frames_run += 1
        return frames_run

    # ------------------------------------------------------------------------------ one frame

    def _call_hook(self, name: str, hook: Callable[..., Any], *args: Any) -> Any:
        try:
            return hook(*args)
        except Exception as err:  # a fault layer must never stop the plant
            self.hook_errors[name] = self.hook_errors.get(name, 0) + 1
            self.last_error = f"hook {name}: {type(err).__name__}: {err}"
            return None

    def _stamp(self) -> float:
        return self._stamp_origin_s + (self.clock.now_ns() - self._start_ns) * 1e-9

    def _catch_up_to(self, index: int) -> None:
        """Integrate with the held inputs up to plant time ``index * period`` (at most
        ``max_catch_up_frames`` of it; the rest is lost plant time, counted)."""
        missing = index - self._next_index
        if missing <= 0 or self.state == PLANT_STATE_FAULT or self._paused:
            self._next_index = max(self._next_index, index)
            return
        if missing > self.max_catch_up_frames:
            self.lost_frames += missing - self.max_catch_up_frames
            missing = self.max_catch_up_frames
        self._step_frames(missing, (index - missing) * self.period_s)
        self.catch_up_frames += missing
        self._next_index = index
        if self.state != PLANT_STATE_FAULT:
            self._readings_now = self.solver.readings(self.x, self._u).tolist()

    def _step_frames(self, count: int, t_s: float) -> bool:
        """``count`` solver frames with the current inputs; Fault (rolled back) if non-finite."""
        x = self.x
        np.copyto(self._x_good, x)
        step = self.solver.step
        for done in range(count):
            if not step(x, self._u):
                np.copyto(x, self._x_good)
                self._enter_fault(
                    t_s,
                    f"the model state became non-finite in the step from t = "
                    f"{t_s + done * self.period_s:.6f} s",
                )
                return False
            if count > 1:
                np.copyto(self._x_good, x)
        return True

    def _frame(self, frame: Frame) -> None:
        index = frame.index
        t_s = index * self.period_s
        self.time_s = t_s
        hooks = self.hooks
        recorder = self.recorder

        if frame.skipped_frames:
            self._catch_up_to(index)

        # RX: everything waiting, never blocking.
        bus = self.bus
        if bus is not self._filtered_bus:
            self._filter_bus(bus)
        received: list[can.Message] = []
        while True:
            try:
                message = bus.recv(timeout=0.0)
            except _BUS_ERRORS as err:
                self.rx_errors += 1
                self._bus_failed(f"bus recv: {type(err).__name__}: {err}")
                break
            if message is None:
                break
            received.append(message)
        if received:
            self._bus_failing_since_ns = None
            self.rx_frames += len(received)
            if recorder is not None:
                stamp = self._stamp()
                for message in received:
                    message.timestamp = stamp
                self._log_rx = received
        frames = received
        hooked_names = self._hooked
        if "on_rx_frames" in hooked_names:
            frames = self._call_hook("on_rx_frames", hooks.on_rx_frames, t_s, received)
            if frames is None:
                frames = received

        # Decode: the newest valid value of each command wins.
        codec = self.codec
        values = codec.received
        held = self._held_inputs
        rx_accepted = self._rx_accepted
        rx_actions = self._rx_actions
        supervisor = self.supervisor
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
                self._command_seen = True
            if not bench_or_fault:
                continue
            if name in self._bench_control_messages:
                self._bench_control(int(values["bench_command"]), index, t_s)
            if name in self._fault_trigger_messages:
                self.bench_faults += 1
                self._call_hook(
                    "on_bench_fault",
                    hooks.on_bench_fault,
                    t_s,
                    int(values["fault_id"]),
                    bool(values["fault_on"]),
                    float(values["fault_value"]),
                )

        # Supervision and the state this frame reports.
        timed_out = self.supervisor.check(index)
        self._update_state(timed_out, t_s)
        safe = timed_out or self.bus_down

        # Commands of the step: the held commands, the safe values while timed out, the hooks.
        u = self._u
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
                    self.non_finite_commands += 1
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

        if recorder is not None:
            # Formatted and written after the deadline-critical part (housekeeping).
            self._log_row = (
                t_s,
                *u.tolist(),
                *self._readings_now,
                self.state,
                int(timed_out),
                self._active_fault_bits(),
                self._overrun_count(),
            )

        # Step.
        stepping = self.state != PLANT_STATE_FAULT and not self._paused
        if stepping and self._step_frames(1, t_s):
            self._readings_now = self.solver.readings(self.x, u).tolist()

        # Readings, then TX.
        readings = dict(zip(self.model.output_names, self._readings_now, strict=True))
        readings["plant_state"] = self.state
        readings["rx_timeout"] = int(timed_out)
        readings["overrun_count"] = self._overrun_count()
        readings["active_faults"] = self._active_fault_bits()
        if "on_readings" in hooked_names:
            hooked = self._call_hook("on_readings", hooks.on_readings, t_s, readings)
            if isinstance(hooked, dict):
                readings = hooked
        # A sum of finite numbers is finite (unless beyond 1e308, itself a reason to stop): one
        # check for the model's readings; a hook may have touched any value, so then each one.
        if self.state != PLANT_STATE_FAULT and (
            "on_readings" in hooked_names or not math.isfinite(sum(self._readings_now))
        ):
            for name, value in readings.items():
                if not math.isfinite(value):
                    self._enter_fault(t_s, f"reading {name} became non-finite ({value!r})")
                    readings["plant_state"] = self.state
                    break
        self._last_readings = readings

        due = self._due_messages(index, frame.skipped_frames)
        if self.state == PLANT_STATE_FAULT:
            due = tuple(name for name in due if name in self._status_messages)
            if due:
                # Only the status goes out: every value it carries is a finite integer.
                readings = {
                    "plant_state": self.state,
                    "rx_timeout": readings.get("rx_timeout", 0),
                    "overrun_count": self._overrun_count(),
                    "active_faults": self._active_fault_bits(),
                }
        tx_hooked = "on_tx_frames" in hooked_names
        if not due:
            if tx_hooked:
                self._call_hook("on_tx_frames", hooks.on_tx_frames, t_s, [])
            return
        stamp = self._stamp() if recorder is not None else t_s
        encoded = codec.encode(readings, due, stamp)
        to_send = encoded
        if tx_hooked:
            to_send = self._call_hook("on_tx_frames", hooks.on_tx_frames, t_s, encoded)
            if to_send is None:
                to_send = encoded
        if self.bus_offline:
            self.tx_unsent += len(to_send)
            return
        sent: list[can.Message] = []
        for message in to_send:
            try:
                bus.send(message, timeout=0.0)
            except _BUS_ERRORS as err:
                self.tx_errors += 1
                self._bus_failed(f"bus send: {type(err).__name__}: {err}")
                continue
            sent.append(message)
        if sent:
            self._bus_failing_since_ns = None
        self.tx_frames += len(sent)
        if recorder is not None:
            self._log_tx = sent

    def _filter_bus(self, bus: can.BusABC) -> None:
        """Set the receive filters on ``bus`` (a bus the loop reads from for the first time)."""
        previous = self._filtered_bus
        if previous is not None:
            self._filtered_before += _filtered_count(previous) or 0
        self._filtered_bus = bus
        self._rx_filter_where = None
        if self._rx_filters is None:
            return
        where = filter_place(bus)
        if where is None:
            # python-can's own recv(timeout=0) ends at the first frame its software filter rejects
            # (frames behind it wait a frame, then pile up): such a bus gets no filter.
            return
        try:
            bus.set_filters(self._rx_filters)
            if where == "kernel" and not getattr(bus, "_is_filtered", False):
                bus.set_filters(None)  # the kernel refused them: python-can filters in software
                where = None
        except Exception as err:  # a backend that refuses filters still delivers every frame
            self.rx_filter_errors += 1
            self.last_error = f"bus set_filters: {type(err).__name__}: {err}"
            where = None
        self._rx_filter_where = where

    def _rx_filter_summary(self) -> dict[str, Any]:
        """What the receive filter kept away, where the bus or the interface counts it."""
        filtered = _filtered_count(self._filtered_bus) if self._filtered_bus is not None else None
        interface: dict[str, int] | None = None
        if self._interface_at_start is not None:
            now = interface_counters(self.settings.bus.channel) or {}
            interface = {k: now[k] - v for k, v in self._interface_at_start.items() if k in now}
        return {
            "mode": self.settings.rx_filter,
            "ids": [f"0x{f['can_id']:X}" for f in self._rx_filters or ()],
            # Where the filter runs on the current bus: "virtual" (hil_plant's virtual bus, in
            # Python, counted), "kernel" (SocketCAN), or None (no filter: every frame is decoded).
            "applied_in": self._rx_filter_where,
            # Frames the filter rejected, counted by the bus (the virtual bus); None where the
            # kernel or the adapter drops them unseen (SocketCAN): see "interface".
            "filtered_frames": (
                None
                if filtered is None and not self._filtered_before
                else (filtered or 0) + self._filtered_before
            ),
            # The interface's own counters over the run (SocketCAN, Linux): every frame it received,
            # for any socket, against bus.rx_frames that reached the plant.
            "interface": interface,
            "errors": self.rx_filter_errors,
        }

    def _rx_rate_summary(self) -> dict[str, Any]:
        """Accepted frames per second of each received message against its DBC cycle rate."""
        plant_s = (self._next_index - self.lost_frames) * self.period_s
        messages: dict[str, Any] = {}
        over_rate: list[str] = []
        for name, count in self._rx_accepted.items():
            cycle_ms = self._rx_cycle_ms.get(name)
            per_s = count / plant_s if plant_s > 0 else 0.0
            entry: dict[str, Any] = {"accepted": count, "per_s": round(per_s, 3)}
            if cycle_ms:
                entry["cycle_per_s"] = round(1000.0 / cycle_ms, 3)
                entry["x_cycle"] = round(per_s * cycle_ms / 1000.0, 3)
                if per_s * cycle_ms / 1000.0 > _OVER_RATE_FACTOR:
                    over_rate.append(name)
            messages[name] = entry
        frames = self.scheduler.stats.frames
        return {
            "rx_frames_per_frame": round(self.rx_frames / frames, 3) if frames else 0.0,
            "messages": messages,
            # Messages accepted at more than 1.5x their cycle rate: a flood (the newest wins).
            "over_rate": over_rate,
        }

    def _bus_failed(self, what: str) -> None:
        self.last_error = what
        if self._bus_failing_since_ns is None:
            self._bus_failing_since_ns = self.clock.now_ns()

    def _check_bus_loss(self, t_s: float) -> None:
        """After each frame: is the bus lost, back, or due for a reconnection attempt?"""
        if self.bus_down:
            self._while_bus_down(t_s)
            return
        since = self._bus_failing_since_ns
        if since is None or self.clock.now_ns() - since < self._bus_loss_ns:
            return
        # Lost: every bus call has failed for loss_timeout_s (the interface went away).
        reason = f"every bus call failed for {self.settings.loss_timeout_s:g} s (last: {self.last_error})"
        self.bus_lost_reason = f"t = {t_s:.3f} s: {reason}"
        self.bus_down = True
        self.bus_losses += 1
        self._bus_down_since_s = t_s
        self._failed_opens_this_loss = 0
        self._update_state(self.supervisor.timed_out, t_s)
        for position, _, safe_value in self._safe_inputs:
            self._u[position] = safe_value  # at once: a stop runs no further frame
        on_loss = self.settings.on_loss
        self._bus_event(t_s, "bus lost", reason=self.last_error)
        if on_loss == "stop":
            then = "stopping"
            self.request_stop()
        elif on_loss == "reconnect":
            lost_bus, self.bus = self.bus, _DetachedBus()
            self.bus_offline = True
            shutdown_quietly(lost_bus)
            wait_s = self.settings.reconnect.backoff_s(0)
            self._reconnect_due_ns = self.clock.now_ns() + round(wait_s * 1e9)
            then = f"reconnecting, first attempt in {wait_s:g} s"
        else:
            then = "continuing on the same bus"
        self._say(
            f"bus {self._bus_name()} lost at t = {t_s:.3f} s: {reason}; plant in its safe state; {then}"
        )

    def _while_bus_down(self, t_s: float) -> None:
        if not self.bus_offline:
            # continue: the same bus; a call that worked (send or receive) ends the loss.
            if self._bus_failing_since_ns is None and self.settings.on_loss == "continue":
                self._bus_back(t_s, "bus back", "a bus call works again")
            return
        opening = self._opening
        if opening is None:
            if self._stop or self.clock.now_ns() < self._reconnect_due_ns:
                return
            self.reconnect_attempts += 1
            factory = self.bus_factory if self.bus_factory is not None else self._open_configured_bus
            self._opening = opening = BusOpening(factory, threaded=self._threaded_open)
        if not opening.done:
            return  # an open in its thread: checked again next frame
        self._opening = None
        self.open_s_max = max(self.open_s_max, opening.open_s)
        bus = opening.bus
        if bus is None:
            self.failed_opens += 1
            self._failed_opens_this_loss += 1
            self.last_open_error = opening.error
            self.last_error = f"bus open: {opening.error}"
            limit = self.settings.reconnect.max_attempts
            if limit and self._failed_opens_this_loss >= limit:
                self.reconnect_gave_up = True
                self._bus_event(t_s, "bus reconnect gave up", attempts=self._failed_opens_this_loss)
                self._say(
                    f"bus {self._bus_name()}: gave up at t = {t_s:.3f} s after {limit} failed "
                    f"attempts to open it (last: {opening.error}); stopping"
                )
                self.request_stop()
                return
            wait_s = self.settings.reconnect.backoff_s(self._failed_opens_this_loss)
            self._reconnect_due_ns = self.clock.now_ns() + round(wait_s * 1e9)
            if self._failed_opens_this_loss == 1:  # the first only: the others are counted
                self._say(
                    f"bus {self._bus_name()}: reconnect attempt 1 failed at t = {t_s:.3f} s: "
                    f"{opening.error}; retrying with backoff up to "
                    f"{self.settings.reconnect.max_backoff_s:g} s"
                )
            return
        shutdown_quietly(self.bus)  # the stand-in
        self.bus = bus
        self.bus_offline = False
        self._bus_back(t_s, "bus reconnected", f"attempt {self._failed_opens_this_loss + 1} opened it")

    def _bus_back(self, t_s: float, event: str, how: str) -> None:
        down_s = t_s - self._bus_down_since_s
        self.bus_down_s += down_s
        self.bus_down = False
        self.bus_recoveries += 1
        self._bus_failing_since_ns = None
        self._update_state(self.supervisor.timed_out, t_s)
        details: dict[str, Any] = {"down_s": round(down_s, 6)}
        if event == "bus reconnected":
            details["attempt"] = self._failed_opens_this_loss + 1
        self._bus_event(t_s, event, **details)
        self._say(
            f"bus {self._bus_name()} {event.removeprefix('bus ')} at t = {t_s:.3f} s, "
            f"{down_s:.3f} s after the loss: {how}"
        )

    def _open_configured_bus(self) -> can.BusABC:
        from hil_plant.bus.open_bus import open_bus

        return open_bus(self.settings.bus)

    def _bus_event(self, t_s: float, event: str, **details: Any) -> None:
        entry: dict[str, Any] = {"t_s": round(t_s, 9), "event": event, **details}
        self.state_changes_total += 1
        if len(self.state_changes) < _MAX_STATE_CHANGES:
            self.state_changes.append(entry)
        if len(self.bus_events) < _MAX_STATE_CHANGES:
            self.bus_events.append(entry)

    def _bus_name(self) -> str:
        return f"{self.settings.bus.interface} {self.settings.bus.channel}"

    def _say(self, line: str) -> None:
        if self.notify is None:
            return
        try:
            self.notify(line)
        except Exception as err:  # a broken stream must not stop the plant
            self.internal_errors += 1
            self.last_error = f"notify: {type(err).__name__}: {err}"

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

    def _after_frame(self, frame: Frame) -> None:
        """Everything after the deadline-critical part: peers, logs, status line."""
        clock = self.clock
        began_ns = clock.now_ns()
        t_s = frame.index * self.period_s
        for peer in self.peers:
            try:
                peer(t_s)
            except Exception as err:  # a broken peer is counted, the plant keeps running
                self.peer_errors += 1
                self.last_error = f"peer: {type(err).__name__}: {err}"
        recorder = self.recorder
        if recorder is not None:
            self._flush_frame_log(recorder)
            recorder.tick()
        if self.status_line is not None:
            self._status_frames += 1
            self.status_line.tick(self._status_text_fn)
        self.housekeeping.record_ns(clock.now_ns() - began_ns)

    def _flush_frame_log(self, recorder: RunRecorder) -> None:
        if self._log_row is not None:
            recorder.row(self._log_row)
            self._log_row = None
        if self._log_rx:
            recorder.frames(self._log_rx)
            self._log_rx = []
        if self._log_tx:
            recorder.frames(self._log_tx)
            self._log_tx = []

    # ------------------------------------------------------------------------------ state

    def _overrun_count(self) -> int:
        return min(self.scheduler.stats.overruns, _OVERRUN_COUNT_MAX)

    def _active_fault_bits(self) -> int:
        if "active_fault_bits" not in self._hooked:
            return 0
        bits = self._call_hook("active_fault_bits", self.hooks.active_fault_bits)
        if not isinstance(bits, int):
            return 0
        return bits & _ACTIVE_FAULTS_MASK

    def _set_state(self, state: int, t_s: float, reason: str | None = None) -> None:
        if state == self.state:
            return
        self.state = state
        if state == PLANT_STATE_SAFE:
            self.safe_entries += 1
        self.state_changes_total += 1
        if len(self.state_changes) < _MAX_STATE_CHANGES:
            change: dict[str, Any] = {"t_s": round(t_s, 9), "state": STATE_NAMES[state]}
            if reason is not None:
                change["reason"] = reason
            self.state_changes.append(change)

    def _update_state(self, timed_out: bool, t_s: float) -> None:
        if self.state == PLANT_STATE_FAULT:
            return
        if self._paused:
            self._set_state(PLANT_STATE_PAUSED, t_s)
        elif self.bus_down:
            self._set_state(PLANT_STATE_SAFE, t_s, "bus lost")
        elif timed_out:
            self._set_state(PLANT_STATE_SAFE, t_s, "rx timeout")
        elif self._command_seen:
            self._set_state(PLANT_STATE_RUNNING, t_s)
        else:
            self._set_state(PLANT_STATE_INIT, t_s)

    def _enter_fault(self, t_s: float, reason: str) -> None:
        if self.state == PLANT_STATE_FAULT:
            return
        self.fault_entries += 1
        self.fault_reason = f"t = {t_s:.6f} s: {reason}"
        self._set_state(PLANT_STATE_FAULT, t_s, reason)

    def _bench_control(self, command: int, index: int, t_s: float) -> None:
        """PlantControl: act on a change of Command only (the bench repeats it cyclically)."""
        if command == self._last_bench_command:
            return
        self._last_bench_command = command
        self.bench_commands += 1
        if command == BENCH_COMMAND_PAUSE:
            self._paused = True
        elif command == BENCH_COMMAND_RUN:
            self._paused = False
        elif command == BENCH_COMMAND_RESET:
            self._reset(index, t_s)

    def _reset(self, index: int, t_s: float) -> None:
        """Back to the config's initial state, inputs and parameters; Fault and pause cleared."""
        self.resets += 1
        np.copyto(self.x, self._x0)
        self._held_inputs[:] = [float(v) for v in self._initial_inputs]
        np.copyto(self._u, self._initial_inputs)
        if self._applied_params is not self.config.params:
            self.solver.set_params(self.config.params)
            self._applied_params = self.config.params
        self._readings_now = self.solver.readings(self.x, self._u).tolist()
        self.supervisor.reset(index)
        # The command frames decoded after the reset in this drain still count: only older
        # sequences are forgotten.
        self.codec.reset_sequences()
        self._command_seen = False
        self._paused = False
        self.fault_reason = None
        self.state = PLANT_STATE_INIT
        self.state_changes_total += 1
        if len(self.state_changes) < _MAX_STATE_CHANGES:
            self.state_changes.append({"t_s": round(t_s, 9), "state": "Init", "reason": "bench reset"})
        self._call_hook("on_reset", self.hooks.on_reset, t_s)

    # ------------------------------------------------------------------------------ reporting

    @property
    def readings(self) -> dict[str, float]:
        """The readings of the last frame, as encoded (status included)."""
        return dict(self._last_readings)

    @property
    def commands(self) -> dict[str, float]:
        """The inputs the last step applied."""
        return dict(zip(self.model.input_names, self._u.tolist(), strict=True))

    def status_text(self) -> str:
        """The live status line (``StatusLine``)."""
        now_s = time.monotonic()
        elapsed_s = now_s - self._status_wall_s
        rate_hz = self._status_frames / elapsed_s if elapsed_s > 0 else 0.0
        self._status_wall_s = now_s
        self._status_frames = 0
        stats = self.scheduler.stats
        rx = "RX TIMEOUT" if self.supervisor.timed_out else ("RX ok" if self._command_seen else "RX none")
        if self.bus_down:
            rx = f"BUS LOST | {rx}"
        values = {**self.commands, **self._last_readings}
        # a peer that follows setpoints (ReferenceController.setpoints) says which reading each is for
        setpoints: dict[str, float] = {}
        for peer in self.peers:
            if callable(peer_setpoints := getattr(peer, "setpoints", None)):
                setpoints.update(peer_setpoints())
        shown = format_fields(self.config.rig.status_fields, values, setpoints)
        return (
            f"t {self.time_s:8.2f} s | {rate_hz:6.0f} Hz | late p99 "
            f"{stats.lateness.percentile_us(99):6.1f} us | overruns {stats.overruns} | {rx} | "
            f"{self.state_name} | {shown}"
        )

    def summary(self) -> dict[str, Any]:
        """Everything the run measured, JSON-ready."""
        stats = self.scheduler.stats
        supervisor = self.supervisor
        summary: dict[str, Any] = {
            "plant": self.model.name,
            "config": self.config.path,
            "rate_hz": self.rate_hz,
            "frames": stats.frames,
            "plant_time_s": round((self._next_index - self.lost_frames) * self.period_s, 9),
            "frame_time_s": round(self._next_index * self.period_s, 9),
            "wall_s": round(time.monotonic() - self._wall_started_s, 3) if self._started else 0.0,
            "state": self.state_name,
            "fault_reason": self.fault_reason,
            "timing": {
                "lateness_us": stats.lateness.as_dict(),
                "compute_us": stats.compute.as_dict(),
                "housekeeping_us": self.housekeeping.as_dict(),
                "overruns": stats.overruns,
                "skipped_frames": stats.skipped_frames,
                "catch_up_frames": self.catch_up_frames,
                "lost_frames": self.lost_frames,
                "max_catch_up_frames": self.max_catch_up_frames,
            },
            "bus": {
                **describe_bus(self.settings),
                "rx_frames": self.rx_frames,
                "rx_errors": self.rx_errors,
                "tx_frames": self.tx_frames,
                "tx_errors": self.tx_errors,
                "lost": self.bus_lost_reason is not None,
                "lost_reason": self.bus_lost_reason,
                "on_loss": self.settings.on_loss,
                "bus_lost": self.bus_down,
                "losses": self.bus_losses,
                "recoveries": self.bus_recoveries,
                "down_s": round(
                    self.bus_down_s + (self.time_s - self._bus_down_since_s if self.bus_down else 0.0), 6
                ),
                "reconnect_attempts": self.reconnect_attempts,
                "failed_opens": self.failed_opens,
                "last_open_error": self.last_open_error,
                "open_s_max": round(self.open_s_max, 6),
                "reconnect_gave_up": self.reconnect_gave_up,
                "tx_unsent": self.tx_unsent,
                "events": list(self.bus_events),
                "codec": self.codec.counters.as_dict(),
                "rx_filter": self._rx_filter_summary(),
                "rx_rate": self._rx_rate_summary(),
            },
            "supervision": {
                "timeout_frames": dict(supervisor.limits_frames),
                "rx_timeouts": supervisor.timeouts,
                "recoveries": supervisor.recoveries,
                "rx_timeout_now": supervisor.timed_out,
                "safe_entries": self.safe_entries,
            },
            "bench": {
                "commands": self.bench_commands,
                "resets": self.resets,
                "fault_triggers": self.bench_faults,
            },
            "state_changes": list(self.state_changes),
            "state_changes_total": self.state_changes_total,
            "problems": {
                "hook_errors": dict(self.hook_errors),
                "peer_errors": self.peer_errors,
                "internal_errors": self.internal_errors,
                "non_finite_commands": self.non_finite_commands,
                "fault_entries": self.fault_entries,
                "last_error": self.last_error,
            },
            "final": {
                "commands": self.commands,
                "readings": {k: _json_number(v) for k, v in self._last_readings.items()},
            },
        }
        events = self._call_hook("events", self.hooks.events)
        summary["fault_events"] = events if isinstance(events, list) else []
        peer_summaries = [
            peer_summary() for peer in self.peers if callable(peer_summary := getattr(peer, "summary", None))
        ]
        if peer_summaries:
            summary["peers"] = peer_summaries
        if self.recorder is not None:
            summary["log"] = self.recorder.as_dict()
        return summary

    def close(self) -> dict[str, Any]:
        """End the run: close the live line and the logs (summary.json included); the summary."""
        if self.status_line is not None:
            self.status_line.close()
        if self._opening is not None:
            self._opening.abandon()  # a bus it opens after the run is shut down at once
            self._opening = None
        summary = self.summary()
        if self.recorder is not None:
            recorder = self.recorder
            self._flush_frame_log(recorder)
            recorder.close(summary)
            summary["log"] = recorder.as_dict()
        return summary


def _filtered_count(bus: can.BusABC) -> int | None:
    """Frames a receive filter rejected, where the bus counts them (hil_plant's VirtualBus)."""
    count = getattr(bus, "filtered_frames", None)
    return count if isinstance(count, int) else None


def _json_number(value: float) -> float | int | None:
    """JSON has no NaN or infinity: those become null; integers (status values) stay integers."""
    if isinstance(value, int):
        return value
    number = float(value)
    return number if math.isfinite(number) else None


def csv_header(model: PlantModel) -> tuple[str, ...]:
    """Columns of a run's signals CSV: time_s, the inputs, the readings, the status columns."""
    return ("time_s", *model.input_names, *model.output_names, *STATUS_COLUMNS)
