#!/usr/bin/env python3
"""The reference controller: a separate process that closes hil_plant's loop over CAN, DBC only.

It knows nothing of the plant model: it reads the plant's feedback frames, runs a PID
(``hil_plant.controllers``: speed PI for hst -> ``valve_current_mA``, position PID for cylinder ->
``valve_cmd_pct``; anti-windup, derivative on measurement) and sends its valve command message with
alive counter and CRC at the message's cycle time, on a ``FixedRateScheduler`` with the wall clock.
The setpoint is the test bench's ``HstSetpoint``/``CylSetpoint`` message once one arrives, until
then ``--setpoint``.

Usage::

    .venv/bin/python tools/reference_controller.py --plant hst --interface socketcan --channel vcan0
    .venv/bin/python tools/reference_controller.py --plant cylinder --setpoint 120 --duration 10

It runs until ``--duration`` seconds have passed or SIGINT/SIGTERM, then prints a JSON summary as
its last line on stdout. Bad arguments end with ``error: ...`` and status 2; a bus that cannot be
opened with status 3.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from typing import Any

from hil_plant.bus.open_bus import BusConfig, open_bus
from hil_plant.controllers import ReferenceController
from hil_plant.errors import BusError, InputError
from hil_plant.rigs import get_rig, rig_names
from hil_plant.runtime.clock import Clock, WallClock
from hil_plant.runtime.scheduler import FixedRateScheduler
from hil_plant.runtime.settings import default_channel
from hil_plant.runtime.signals import stop_on_signals


class _ArgumentParser(argparse.ArgumentParser):
    """Bad arguments as ``error: <prog>: <what>`` with status 2, as ``hil-plant`` reports them."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"error: {self.prog}: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _ArgumentParser(
        prog="reference_controller.py",
        description="Reference PID controller for hil_plant over CAN (DBC only).",
    )
    parser.add_argument(
        "--plant",
        choices=[name for name in rig_names() if get_rig(name).reference_loop is not None],
        default="hst",
        help="default: hst",
    )
    parser.add_argument("--config", help="plant config YAML whose bus.signals map to use (and its plant)")
    parser.add_argument("--interface", default="socketcan", help="python-can interface (default: socketcan)")
    parser.add_argument("--channel", help="bus channel (default: vcan0 for socketcan, hil_plant for virtual)")
    parser.add_argument("--bitrate", type=int, default=None, help="bit/s, where the interface sets it")
    parser.add_argument(
        "--setpoint", type=float, help="setpoint until the bench sends one (hst rad/s, cylinder mm)"
    )
    parser.add_argument("--duration", type=float, default=0.0, help="seconds to run; 0: until stopped")
    parser.add_argument("--kp", type=float, help="override the tuned proportional gain")
    parser.add_argument("--ki", type=float, help="override the tuned integral gain")
    parser.add_argument("--kd", type=float, help="override the tuned derivative gain")
    parser.add_argument(
        "--realtime", action="store_true", help="SCHED_FIFO, mlockall, gc off, 1 ns timer slack"
    )
    return parser


def _check(args: argparse.Namespace) -> None:
    for name in ("setpoint", "kp", "ki", "kd"):
        value = getattr(args, name)
        if value is not None and not math.isfinite(value):
            raise InputError(f"--{name}", f"must be finite, got {value}")
    for name in ("kp", "ki", "kd"):
        value = getattr(args, name)
        if value is not None and value < 0:
            raise InputError(f"--{name}", f"must be >= 0, got {value}")
    if not (math.isfinite(args.duration) and args.duration >= 0):
        raise InputError("--duration", f"must be a number of seconds >= 0, got {args.duration}")
    if args.bitrate is not None and args.bitrate <= 0:
        raise InputError("--bitrate", f"must be a positive number of bit/s, got {args.bitrate}")


def run_controller(controller: ReferenceController, clock: Clock, duration_s: float | None) -> dict[str, Any]:
    """Step ``controller`` at its cycle on ``clock`` until ``duration_s`` or SIGINT/SIGTERM."""
    scheduler = FixedRateScheduler(round(controller.cycle_s * 1e9), clock)
    end_index = round(duration_s / controller.cycle_s) if duration_s else None
    with stop_on_signals(scheduler.request_stop) as received:
        while not scheduler.stop_requested:
            frame = scheduler.wait()
            if end_index is not None and frame.index >= end_index:
                break
            controller.step(frame.index * controller.cycle_s)
            scheduler.frame_done()
    return {
        **controller.summary(),
        "duration_s": duration_s,
        "stopped_by_signal": bool(received),
        "scheduler": scheduler.stats.as_dict(),
    }


def main(argv: Sequence[str] | None = None, clock: Clock | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        _check(args)
        plant = args.plant
        signal_map = None
        if args.config:
            from hil_plant.config import load_config, resolve_config
            from hil_plant.runtime.settings import LoopSettings

            config = load_config(resolve_config(args.config))
            plant = config.model.name
            signal_map = LoopSettings.from_config(config).signal_map
        channel = args.channel or default_channel(args.interface)
        if channel is None:
            raise InputError("--channel", f"interface {args.interface} needs a channel")
        bus = open_bus(BusConfig(interface=args.interface, channel=channel, bitrate=args.bitrate or 500_000))
    except InputError as err:
        sys.stderr.write(f"error: {err}\n")
        return 2
    except BusError as err:
        sys.stderr.write(f"error: bus: {err}\n" + (f"{err.advice}\n" if err.advice else ""))
        return 3
    realtime = None
    try:
        controller = ReferenceController(plant, bus, setpoint=args.setpoint, signal_map=signal_map)
        changes = {
            name: getattr(args, name) for name in ("kp", "ki", "kd") if getattr(args, name) is not None
        }
        if changes:
            controller = ReferenceController(
                plant,
                bus,
                setpoint=args.setpoint,
                spec=controller.spec.with_gains(**changes),
                signal_map=signal_map,
            )
        if args.realtime:
            from hil_plant.runtime.realtime import RealtimeRequest, apply_realtime

            realtime = apply_realtime(RealtimeRequest())
            sys.stderr.write(realtime.summary() + "\n")
        spec = controller.spec
        sys.stderr.write(
            f"reference controller: {spec.plant} {spec.measurement_name} -> {spec.command_name}, "
            f"setpoint {controller.setpoint:g}, on {args.interface} {channel}\n"
        )
        sys.stderr.flush()
        summary = run_controller(
            controller, clock if clock is not None else WallClock(), args.duration or None
        )
    finally:
        bus.shutdown()
        if realtime is not None:
            realtime.restore()
    summary["interface"] = args.interface
    summary["channel"] = channel
    sys.stdout.write(json.dumps(summary) + "\n")
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
