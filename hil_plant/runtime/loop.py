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

The ideas of the loop are modules of their own, each reporting its part of the summary:

======================  ==========================================================================
module                  idea
======================  ==========================================================================
``pipeline``            ``FramePipeline``: one frame, rx -> decode -> supervise -> step -> tx
``link``                ``BusLink``: receive and send, the receive filter, bus loss, reconnection
``plant_state``         ``PlantStateMachine``: Init, Running, Safe, Paused, Fault; bench commands
``problems``            ``LoopProblems``: what failed without stopping the loop, counted
this module             ``PlantLoop``: the deadlines, the frames in order, peers, logs, the summary
======================  ==========================================================================

Nothing raised in the loop stops it: a hook, a peer, the bus or the log folder that fails is
counted and reported in the summary.

With a ``SimulatedClock`` and in-process peers the loop runs in lockstep, never sleeps, and gives
the same frame log for the same inputs.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import can

from hil_plant.bus.codec import PlantCodec
from hil_plant.config import PlantConfig
from hil_plant.models.base import FloatArray, PlantModel
from hil_plant.runtime.clock import Clock, WallClock
from hil_plant.runtime.hooks import FrameHooks
from hil_plant.runtime.link import BusLink
from hil_plant.runtime.pipeline import FramePipeline
from hil_plant.runtime.plant_state import STATE_NAMES, PlantStateMachine
from hil_plant.runtime.problems import LoopProblems
from hil_plant.runtime.reconnect import BusFactory
from hil_plant.runtime.recorder import RunRecorder
from hil_plant.runtime.scheduler import FixedRateScheduler, Frame
from hil_plant.runtime.settings import LoopSettings
from hil_plant.runtime.stats import DurationHistogram
from hil_plant.runtime.status import StatusLine, format_fields
from hil_plant.runtime.supervision import RxTimeoutSupervisor
from hil_plant.solver.simulate import Solver

__all__ = ["STATE_NAMES", "STATUS_COLUMNS", "Peer", "PlantLoop", "csv_header"]

#: A peer stepped once per frame after the plant's TX, with the frame's time in s.
Peer = Callable[[float], object]

#: Extra columns of the signals CSV after the readings.
STATUS_COLUMNS: tuple[str, ...] = ("plant_state", "rx_timeout", "active_faults", "overrun_count")

#: Longest stall whose skipped frames one frame integrates (module docstring, "catch up").
DEFAULT_MAX_CATCH_UP_S = 0.1


class PlantLoop:
    """The real-time plant loop of one plant config on one CAN bus (module docstring).

    Parameters
    ----------
    config : PlantConfig
        The plant: model, parameters, initial inputs, solver settings (``solver.frame_s`` is the
        loop's period) and the ``bus`` section.
    bus : can.BusABC
        The CAN bus the plant receives its commands on and sends its readings to.
    clock : Clock, optional
        The loop's clock; default a new ``WallClock``. A ``SimulatedClock`` runs the loop in
        lockstep, never sleeping.
    settings : LoopSettings, optional
        The ``bus`` section as settings (signal map, RX supervision, safe values, bus loss,
        receive filter); default: ``LoopSettings.from_config(config)``.
    hooks : FrameHooks, optional
        The hook points of each frame (fault injection); default: hooks that change nothing.
        May be replaced between runs (``loop.hooks = ...``).
    peers : sequence of callable ``(t_s) -> object``, optional
        In-process peers (a reference controller on its own virtual bus, a test bench) stepped
        once per frame after the plant's TX; a peer with a ``summary()`` adds it to ``peers``
        of the run's summary.
    recorder : RunRecorder, optional
        Writes the frame log, the signals CSV and summary.json; default none.
    status_line : StatusLine, optional
        The live one-line status on a terminal; default none.
    initial_state : array of float, optional
        The model's state at frame 0; default: the equilibrium of the config's initial inputs.
    max_catch_up_s : float, optional
        The longest stall whose skipped frames one frame integrates (default 0.1 s; >= 0).
    bus_factory : callable ``() -> can.BusABC``, optional
        Opens the bus again for ``bus.on_loss: reconnect``; default: ``open_bus`` of the settings.
    threaded_open : bool, optional
        Open the bus again in a thread of its own; default: on the wall clock only.
    notify : callable ``(line) -> None``, optional
        Gets one line per bus loss, return and failed first reconnection attempt.
    """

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
        self.model = config.model
        self.settings = settings if settings is not None else LoopSettings.from_config(config)
        self.clock: Clock = clock if clock is not None else WallClock()
        self.peers: list[Peer] = list(peers)
        self.status_line = status_line

        self.period_ns = round(config.solver.frame_s * 1e9)
        self.period_s = self.period_ns / 1e9
        self.rate_hz = 1e9 / self.period_ns
        self.scheduler = FixedRateScheduler(self.period_ns, self.clock)

        signal_map = self.settings.signal_map
        self.codec = PlantCodec(signal_map)
        command_cycles = {
            name: float(signal_map.dbc.message(name).cycle_time or 0) or None
            for name in self.settings.supervised_messages
        }
        self.supervisor = RxTimeoutSupervisor.for_messages(
            command_cycles, self.settings.rx_timeout_cycles, self.rate_hz
        )

        # The parts, each its own idea (module docstring); they reach one another only as
        # passed here. A bench reset and a bus loss reach the pipeline through the two callbacks.
        self.problems = LoopProblems()
        self.states = PlantStateMachine(self.supervisor, on_reset=self._reset_pipeline)
        self.link = BusLink(
            self.settings,
            bus,
            self.clock,
            self.codec,
            self.states,
            self.problems,
            on_lost=self._bus_lost,
            request_stop=self.request_stop,
            bus_factory=bus_factory,
            threaded_open=threaded_open,
            notify=notify,
        )
        self.pipeline = FramePipeline(
            config,
            self.settings,
            self.codec,
            self.scheduler,
            self.clock,
            self.states,
            self.link,
            self.problems,
            hooks=hooks if hooks is not None else FrameHooks(),
            recorder=recorder,
            initial_state=initial_state,
            max_catch_up_s=max_catch_up_s,
        )
        self.max_catch_up_frames = self.pipeline.max_catch_up_frames

        # Loop state
        self._stop = False
        self._started = False
        self._wall_started_s = 0.0

        # Statistics beyond the scheduler's and the parts'
        self.housekeeping = DurationHistogram()
        self._status_frames = 0
        self._status_wall_s = 0.0
        self._status_text_fn = self.status_text

    def _reset_pipeline(self, index: int, t_s: float) -> None:
        self.pipeline.reset(index, t_s)

    def _bus_lost(self) -> None:
        self.pipeline.apply_safe_inputs()

    # ------------------------------------------------------------------------------ the parts' state

    @property
    def hooks(self) -> FrameHooks:
        return self.pipeline.hooks

    @hooks.setter
    def hooks(self, hooks: FrameHooks) -> None:
        self.pipeline.hooks = hooks

    @property
    def recorder(self) -> RunRecorder | None:
        return self.pipeline.recorder

    @recorder.setter
    def recorder(self, recorder: RunRecorder | None) -> None:
        self.pipeline.recorder = recorder

    @property
    def solver(self) -> Solver:
        return self.pipeline.solver

    @property
    def x(self) -> FloatArray:
        """The model's state (after the last frame's step)."""
        return self.pipeline.x

    @property
    def time_s(self) -> float:
        """Plant time of the last frame run."""
        return self.pipeline.time_s

    @property
    def state(self) -> int:
        """``PlantStatus.State`` now (``hil_plant.bus.plant_maps.PLANT_STATE_*``)."""
        return self.states.state

    @property
    def state_name(self) -> str:
        return self.states.state_name

    @property
    def fault_reason(self) -> str | None:
        return self.states.fault_reason

    @property
    def _command_seen(self) -> bool:
        return self.states.command_seen

    @property
    def _last_readings(self) -> dict[str, float]:
        return self.pipeline.last_readings

    @property
    def bus(self) -> can.BusABC:
        """The bus now (after a reconnection, the one that replaced the first)."""
        return self.link.bus

    @property
    def bus_factory(self) -> BusFactory | None:
        return self.link.bus_factory

    @property
    def bus_down(self) -> bool:
        return self.link.bus_down

    @property
    def bus_offline(self) -> bool:
        """Whether the lost bus is detached while ``on_loss: reconnect`` opens it again."""
        return self.link.bus_offline

    @property
    def rx_frames(self) -> int:
        return self.link.rx_frames

    @property
    def rx_errors(self) -> int:
        return self.link.rx_errors

    @property
    def tx_frames(self) -> int:
        return self.link.tx_frames

    @property
    def tx_errors(self) -> int:
        return self.link.tx_errors

    @property
    def reconnect_attempts(self) -> int:
        return self.link.reconnect_attempts

    # ------------------------------------------------------------------------------ control

    def request_stop(self) -> None:
        """Stop before the next frame. Safe from a signal handler: it only sets flags."""
        self._stop = True
        self.scheduler.request_stop()

    @property
    def stop_requested(self) -> bool:
        return self._stop

    def csv_header(self) -> tuple[str, ...]:
        """Columns of the signals CSV: time_s, the inputs, the readings, the status."""
        return csv_header(self.model)

    def start(self, start_ns: int | None = None) -> None:
        """Anchor the grid (frame 0 at ``start_ns``, default now) and tell the hooks."""
        if self._started:
            return
        self._started = True
        self.problems.call_hook("on_start", self.hooks.on_start, self.config, self.rate_hz)
        self.scheduler.start(start_ns)
        start = self.scheduler.start_ns
        # The frame log carries Unix time on the wall clock (candump's habit) and plain seconds
        # since the start on any other clock, so a simulated run's log is reproducible.
        self.pipeline.anchor(
            start if start is not None else self.clock.now_ns(),
            time.time() if isinstance(self.clock, WallClock) else 0.0,
        )
        self._wall_started_s = time.monotonic()
        self.link.start()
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
        pipeline = self.pipeline
        end_index: int | None = None
        if duration_s is not None:
            end_index = pipeline.next_index + max(0, round(duration_s / self.period_s))
        scheduler = self.scheduler
        frames_run = 0
        while not self._stop:
            if end_index is not None and pipeline.next_index >= end_index:
                break
            if max_frames is not None and frames_run >= max_frames:
                break
            frame = scheduler.wait()
            if end_index is not None and frame.index >= end_index:
                # An overrun jumped past the end: the frames up to it were integrated as skipped
                # frames would have been, nothing is sent.
                pipeline.catch_up_to(end_index)
                scheduler.frame_done()
                break
            try:
                pipeline.frame(frame)
            except Exception as err:  # the loop must outlive any bug in one frame
                self.problems.internal_errors += 1
                self.problems.last_error = f"frame {frame.index}: {type(err).__name__}: {err}"
            scheduler.frame_done()
            self._after_frame(frame)
            self.link.check_loss(frame.index * self.period_s, self._stop)
            pipeline.next_index = frame.index + 1
            frames_run += 1
        return frames_run

    def _after_frame(self, frame: Frame) -> None:
        """Everything after the deadline-critical part: peers, logs, status line."""
        clock = self.clock
        began_ns = clock.now_ns()
        t_s = frame.index * self.period_s
        for peer in self.peers:
            try:
                peer(t_s)
            except Exception as err:  # a broken peer is counted, the plant keeps running
                self.problems.peer_errors += 1
                self.problems.last_error = f"peer: {type(err).__name__}: {err}"
        recorder = self.recorder
        if recorder is not None:
            self.pipeline.flush_frame_log(recorder)
            recorder.tick(self.summary)
        if self.status_line is not None:
            self._status_frames += 1
            self.status_line.tick(self._status_text_fn)
        self.housekeeping.record_ns(clock.now_ns() - began_ns)

    # ------------------------------------------------------------------------------ reporting

    @property
    def readings(self) -> dict[str, float]:
        """The readings of the last frame, as encoded (status included)."""
        return dict(self.pipeline.last_readings)

    @property
    def commands(self) -> dict[str, float]:
        """The inputs the last step applied."""
        return self.pipeline.commands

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
        """Everything the run measured, JSON-ready: the loop's own figures, and each part's."""
        stats = self.scheduler.stats
        pipeline = self.pipeline
        states = self.states
        plant_s = (pipeline.next_index - pipeline.lost_frames) * self.period_s
        summary: dict[str, Any] = {
            "plant": self.config.rig.name,
            **({"effects": list(self.config.effects)} if self.config.effects else {}),
            "config": self.config.path,
            "rate_hz": self.rate_hz,
            "frames": stats.frames,
            "plant_time_s": round(plant_s, 9),
            "frame_time_s": round(pipeline.next_index * self.period_s, 9),
            "wall_s": round(time.monotonic() - self._wall_started_s, 3) if self._started else 0.0,
            "state": states.state_name,
            "fault_reason": states.fault_reason,
            "timing": {
                "lateness_us": stats.lateness.as_dict(),
                "compute_us": stats.compute.as_dict(),
                "housekeeping_us": self.housekeeping.as_dict(),
                "overruns": stats.overruns,
                "skipped_frames": stats.skipped_frames,
                **pipeline.catch_up_summary(),
            },
            "bus": self.link.summary(pipeline.time_s, plant_s, stats.frames),
            "supervision": states.supervision_summary(),
            "bench": states.bench_summary(),
            "state_changes": list(states.state_changes),
            "state_changes_total": states.state_changes_total,
            "problems": self.problems.summary(states.fault_entries),
            "final": pipeline.final_summary(),
        }
        events = self.problems.call_hook("events", self.hooks.events)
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
        self.link.close()
        summary = {**self.summary(), "complete": True}
        if self.recorder is not None:
            recorder = self.recorder
            self.pipeline.flush_frame_log(recorder)
            recorder.close(summary)
            summary["log"] = recorder.as_dict()
        return summary


def csv_header(model: PlantModel) -> tuple[str, ...]:
    """Columns of a run's signals CSV: time_s, the inputs, the readings, the status columns."""
    return ("time_s", *model.input_names, *model.output_names, *STATUS_COLUMNS)
