"""``hil-plant run``: the real-time plant loop on a CAN bus.

``hil-plant run`` with no arguments is the quick start: the shipped hst config on a python-can
``virtual`` bus, closed by the in-process reference controller (speed setpoint 50 rad/s) for 5 s,
with a live status line on a terminal and the JSON summary as the last line on stdout.

On a bench: ``hil-plant run configs/hst_dasgupta2006.yaml --interface socketcan --channel can0
--realtime --log runs/today`` runs until SIGINT/SIGTERM (or ``--duration``) against an external
controller; every log is flushed on the way out.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from hil_plant.errors import ConfigError
from hil_plant.subcommands.human import add_json_option, report, run_lines, run_warnings
from hil_plant.subcommands.log_options import add_frame_log_options, frame_log_kwargs

if TYPE_CHECKING:
    from hil_plant.config import PlantConfig
    from hil_plant.runtime.hooks import FrameHooks

#: Plant seconds of a run on the virtual bus when --duration is not given (the quick start).
DEFAULT_VIRTUAL_DURATION_S = 5.0
FAULTS_MISSING = "fault scripts need hil_plant.faults (its load_fault_script is not in this build yet)"


def add_subparser(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "run",
        description=(
            "Run the plant model at its frame rate against a controller over CAN, framed as the "
            "DBC says. Without arguments: the hst plant on a virtual bus with the in-process "
            "reference controller for 5 s."
        ),
    )
    parser.add_argument(
        "config",
        nargs="?",
        default="hst",
        help="plant config YAML, or a rig's name for its shipped one (hil-plant rigs; default: hst)",
    )
    parser.add_argument(
        "--interface",
        help="python-can interface: virtual, socketcan, pcan, ... "
        "(default: the config's bus.interface, else virtual)",
    )
    parser.add_argument("--channel", help="bus channel, e.g. vcan0 or can0 (default per interface)")
    parser.add_argument("--bitrate", type=int, help="bit/s, for interfaces that set it (default 500000)")
    parser.add_argument(
        "--duration",
        type=float,
        help=f"plant seconds to run; 0 runs until SIGINT/SIGTERM (default: "
        f"{DEFAULT_VIRTUAL_DURATION_S:g} on the virtual bus, else until stopped)",
    )
    parser.add_argument(
        "--realtime", action="store_true", help="SCHED_FIFO, mlockall, gc off, 1 ns timer slack"
    )
    parser.add_argument(
        "--log", metavar="DIR", help="write DIR/frames.log, DIR/signals.csv, DIR/summary.json"
    )
    add_frame_log_options(parser)
    add_json_option(parser)
    parser.add_argument("--faults", metavar="F", help="fault script (needs hil_plant.faults)")
    controller = parser.add_mutually_exclusive_group()
    controller.add_argument(
        "--with-controller",
        dest="controller",
        action="store_const",
        const=True,
        default=None,
        help="close the loop with the in-process reference controller (default on the virtual bus)",
    )
    controller.add_argument(
        "--no-controller",
        dest="controller",
        action="store_const",
        const=False,
        help="no in-process controller: an external one must send the valve command",
    )
    parser.add_argument(
        "--setpoint",
        type=float,
        help="setpoint of the in-process controller, in its measurement's unit (default: the rig's, "
        "e.g. hst 50 rad/s, cylinder 120 mm)",
    )
    parser.add_argument(
        "--simulated-time",
        action="store_true",
        help="lockstep simulated clock: as fast as the CPU allows (virtual bus only)",
    )
    parser.add_argument(
        "--on-bus-loss",
        choices=("stop", "continue", "reconnect"),
        help="when every bus call has failed for bus.loss_timeout_s (1 s), the bus is lost and the "
        "plant goes to its safe state: stop the run (exit 3), continue on the same bus, or "
        "reconnect: open it again with backoff (bus.reconnect) (default: the config's "
        "bus.on_loss, continue)",
    )
    parser.add_argument(
        "--rate-hz",
        type=float,
        help="loop rate in Hz, overriding the config's solver.frame_s (default: the config's, 1000)",
    )
    parser.add_argument(
        "--rx-timeout-cycles",
        type=int,
        help="command cycles without a valid command before the safe state (default: config, 3)",
    )
    parser.set_defaults(func=run_command)


def _check_args(args: argparse.Namespace) -> None:
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration >= 0):
        raise ConfigError("--duration", f"must be a number of seconds >= 0, got {args.duration}")
    if args.bitrate is not None and args.bitrate <= 0:
        raise ConfigError("--bitrate", f"must be a positive number of bit/s, got {args.bitrate}")
    if args.rx_timeout_cycles is not None and args.rx_timeout_cycles < 1:
        raise ConfigError("--rx-timeout-cycles", f"must be >= 1, got {args.rx_timeout_cycles}")
    if args.setpoint is not None and not math.isfinite(args.setpoint):
        raise ConfigError("--setpoint", f"must be finite, got {args.setpoint}")
    if args.rate_hz is not None and not (math.isfinite(args.rate_hz) and 10.0 <= args.rate_hz <= 20_000.0):
        raise ConfigError("--rate-hz", f"must be within 10..20000 Hz, got {args.rate_hz}")
    if args.channel is not None and not args.channel.strip():
        raise ConfigError("--channel", "must not be empty")


def load_fault_hooks(path: str, config: PlantConfig) -> FrameHooks:
    """The hooks of a fault script, through ``hil_plant.faults.load_fault_script``."""
    try:
        import hil_plant.faults as faults
    except ImportError as err:
        raise ConfigError("--faults", FAULTS_MISSING) from err
    loader: Callable[[str, PlantConfig], FrameHooks] | None = getattr(faults, "load_fault_script", None)
    if loader is None:
        raise ConfigError("--faults", FAULTS_MISSING)
    return loader(path, config)


def run_command(args: argparse.Namespace) -> int:
    import can

    from hil_plant.bus.open_bus import BusConfig, open_bus, shutdown_quietly
    from hil_plant.config import load_config, resolve_config, resolve_shipped_file
    from hil_plant.controllers import ReferenceController
    from hil_plant.runtime.clock import Clock, SimulatedClock, WallClock
    from hil_plant.runtime.loop import PlantLoop, csv_header
    from hil_plant.runtime.realtime import RealtimeRequest, apply_realtime
    from hil_plant.runtime.recorder import RunRecorder
    from hil_plant.runtime.settings import LoopSettings, default_channel
    from hil_plant.runtime.signals import stop_on_signals
    from hil_plant.runtime.status import StatusLine
    from hil_plant.solver.first_run import compile_with_notice

    _check_args(args)
    config = load_config(resolve_config(args.config))
    if args.rate_hz is not None:
        # The solver integrates the model over the new frame with the config's sub-steps.
        config = dataclasses.replace(
            config, solver=dataclasses.replace(config.solver, frame_s=1.0 / args.rate_hz)
        )
    settings = LoopSettings.from_config(config)
    interface = args.interface or settings.bus.interface
    if interface not in can.VALID_INTERFACES:
        known = ", ".join(sorted(can.VALID_INTERFACES))
        raise ConfigError("--interface", f"unknown python-can interface {interface!r} (known: {known})")
    channel: str | int | None = args.channel
    if channel is None:
        channel = settings.bus.channel if interface == settings.bus.interface else default_channel(interface)
    if channel is None:
        raise ConfigError("--channel", f"interface {interface} needs a channel")
    bus_config = BusConfig(
        interface=interface,
        channel=channel,
        bitrate=args.bitrate if args.bitrate is not None else settings.bus.bitrate,
        options=settings.bus.options if interface == settings.bus.interface else {},
    )
    settings = dataclasses.replace(
        settings,
        bus=bus_config,
        rx_timeout_cycles=args.rx_timeout_cycles or settings.rx_timeout_cycles,
        on_loss=args.on_bus_loss or settings.on_loss,
    )
    virtual = interface == "virtual"
    with_controller = args.controller if args.controller is not None else virtual
    duration_s: float | None = args.duration
    if duration_s is None:
        duration_s = DEFAULT_VIRTUAL_DURATION_S if virtual else None
    elif duration_s == 0:
        duration_s = None
    if args.simulated_time:
        if not virtual:
            raise ConfigError(
                "--simulated-time", "needs --interface virtual: a controller on a real bus runs on wall time"
            )
        if duration_s is None:
            raise ConfigError(
                "--simulated-time", "needs a --duration > 0 (it would run as fast as it can, forever)"
            )
    if with_controller is False and args.setpoint is not None:
        raise ConfigError("--setpoint", "is the in-process controller's setpoint: drop --no-controller")
    if args.faults is not None:
        # a shipped fault script by its name alone, from any folder
        args.faults = str(resolve_shipped_file(args.faults, "faults", "fault script"))
    hooks = load_fault_hooks(args.faults, config) if args.faults is not None else None
    # a fault script that switches on an effect runs the rig with that effect attached
    config = getattr(hooks, "config", config)

    clock: Clock = SimulatedClock() if args.simulated_time else WallClock()
    log_kwargs = frame_log_kwargs(args)
    buses: list[can.BusABC] = []
    status_line = StatusLine(sys.stderr)

    def notify(line: str) -> None:
        # One line of its own, also when the live status line is being rewritten in place.
        sys.stderr.write(("\r\x1b[K" if status_line.enabled else "") + f"warning: {line}\n")
        sys.stderr.flush()

    recorder = (
        RunRecorder(args.log, csv_header(config.model), channel=str(channel), on_error=notify, **log_kwargs)
        if args.log or args.frames
        else None
    )
    realtime = apply_realtime(RealtimeRequest()) if args.realtime else None
    if realtime is not None:
        sys.stderr.write(realtime.summary() + "\n")

    def say(line: str) -> None:
        sys.stderr.write(line + "\n")
        sys.stderr.flush()

    if status_line.enabled:
        # a person at a terminal: a word before the first status line (the model loads, the bus opens)
        until = f"for {duration_s:g} s" if duration_s is not None else "until Ctrl-C"
        by = "the in-process controller" if with_controller else "an external controller on the bus"
        rate_hz = 1.0 / config.solver.frame_s
        say(f"starting {config.model.name} at {rate_hz:g} Hz on {interface} {channel}, {by}, {until}")
    loop: PlantLoop | None = None
    try:
        plant_bus = open_bus(bus_config)
        buses.append(plant_bus)
        # after the bus opened (a bus that will not open fails before a first run's long compile),
        # before the loop's frames start
        compile_with_notice(config.model, say)
        peers = []
        if with_controller:
            controller_bus = open_bus(bus_config)
            buses.append(controller_bus)
            peers.append(
                ReferenceController(
                    config.rig.name,
                    controller_bus,
                    setpoint=args.setpoint,
                    signal_map=settings.signal_map,
                )
            )
        loop = PlantLoop(
            config,
            plant_bus,
            clock,
            settings=settings,
            hooks=hooks,
            peers=peers,
            recorder=recorder,
            status_line=status_line,
            notify=notify,
        )
        with stop_on_signals(loop.request_stop):
            loop.run(duration_s=duration_s)
        summary = loop.close()
        recorder = None  # closed with the loop
    finally:
        if recorder is not None:
            recorder.close()
        if loop is not None and loop.bus not in buses:
            buses.append(loop.bus)  # a bus the loop opened again (on_loss: reconnect)
        for bus in buses:
            # a bus the interface took down may fail its close too: the run's own end (or error)
            # is what to tell
            shutdown_quietly(bus)
        if realtime is not None:
            realtime.restore()
    summary["run"] = {
        "interface": interface,
        "channel": channel,
        "simulated_time": bool(args.simulated_time),
        "in_process_controller": bool(with_controller),
        "duration_s": duration_s,
        "stopped_early": loop.stop_requested,
        "realtime": realtime.as_dict() if realtime is not None else None,
    }
    if args.log:
        from pathlib import Path

        from hil_plant.runtime.recorder import SUMMARY_JSON, write_json_atomic

        # Rewritten with the run's own section, which only this command knows.
        write_json_atomic(Path(args.log) / SUMMARY_JSON, summary)
    report(args, summary, run_lines, run_warnings)
    bus_summary = summary["bus"]
    if bus_summary["lost"]:
        if settings.on_loss == "stop":
            sys.stderr.write(f"error: bus: lost {interface} {channel}: {bus_summary['lost_reason']}\n")
            return 3
        if bus_summary["reconnect_gave_up"]:
            sys.stderr.write(
                f"error: bus: lost {interface} {channel} and gave up reconnecting after "
                f"{bus_summary['reconnect']['max_attempts']} failed attempts "
                f"(last: {bus_summary['last_open_error']})\n"
            )
            return 3
        # on_loss: continue or reconnect ran to its end as asked; the losses are in the summary
        # and said here.
        now = "still lost at the end" if bus_summary["bus_lost"] else "back at the end"
        sys.stderr.write(
            f"warning: bus: lost {interface} {channel} {bus_summary['losses']} time(s), "
            f"{bus_summary['recoveries']} back, {now} (last loss: {bus_summary['lost_reason']})\n"
        )
    if summary["state"] == "Fault":
        sys.stderr.write(f"error: plant: {summary['fault_reason']}\n")
        return 1
    return 0
