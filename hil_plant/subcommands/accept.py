"""``hil-plant accept``: run an acceptance plan against a controller and give a verdict per criterion.

Against an external controller in real time (the plant loop on the bus, the setpoints sent on the
setpoint message)::

    hil-plant accept configs/acceptance/hst_speed.yaml --interface socketcan --channel can0 --report out

or in simulated time against an in-process controller (``module:object``; ``reference`` is
``hil_plant.controllers:ReferenceController``)::

    hil-plant accept configs/acceptance/hst_speed.yaml --controller reference --report out

It prints a verdict table, writes ``DIR/junit.xml``, ``DIR/report.md``, ``DIR/report.html``,
``DIR/results.json`` and ``DIR/trace.csv`` with ``--report DIR``, and ends with status 0 when every
criterion passed, 1 when any failed, 2 for a bad plan or bad arguments, 3 for a bus that cannot be
opened.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from hil_plant.errors import ConfigError
from hil_plant.subcommands.log_options import add_frame_log_options, frame_log_kwargs


def add_subparser(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "accept",
        description=(
            "Run an acceptance plan (configs/acceptance/*.yaml) against a controller: an external one "
            "on the bus in real time, or an in-process one (--controller) in simulated time. Exit status "
            "0: every criterion passed; 1: some failed; 2: a bad plan."
        ),
    )
    parser.add_argument(
        "plan",
        help="acceptance plan YAML, or a shipped plan's name (hst_speed: configs/acceptance/hst_speed.yaml)",
    )
    parser.add_argument("--interface", help="python-can interface of the bus to the external controller")
    parser.add_argument("--channel", help="bus channel, e.g. vcan0 or can0 (default per interface)")
    parser.add_argument("--bitrate", type=int, help="bit/s, for interfaces that set it (default 500000)")
    parser.add_argument(
        "--controller",
        metavar="MODULE:OBJECT",
        help="an in-process controller, run in simulated time: 'reference', or e.g. "
        "hil_plant.acceptance.testing_controllers:HighGainController",
    )
    parser.add_argument("--config", help="plant config to use instead of the plan's (same plant)")
    parser.add_argument(
        "--report", metavar="DIR", help="write junit.xml, report.md/.html, results.json, trace.csv"
    )
    parser.add_argument("--log", metavar="DIR", help="the plant loop's frame log, signals CSV and summary")
    add_frame_log_options(parser)
    parser.add_argument("--no-plots", action="store_true", help="reports without the PNG plots (faster)")
    parser.add_argument(
        "--rx-timeout-cycles",
        type=int,
        help="command cycles without a valid command before the safe state (default: config, 3)",
    )
    parser.add_argument(
        "--realtime",
        action="store_true",
        help="real time only: SCHED_FIFO, mlockall, gc off, 1 ns timer slack",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no verdict table")
    parser.add_argument(
        "--json",
        action="store_true",
        help="print the result as one JSON line (the report's results.json, less the file list)",
    )
    parser.set_defaults(func=accept_command)


def _check_args(args: argparse.Namespace) -> None:
    if args.bitrate is not None and args.bitrate <= 0:
        raise ConfigError("--bitrate", f"must be a positive number of bit/s, got {args.bitrate}")
    if args.rx_timeout_cycles is not None and args.rx_timeout_cycles < 1:
        raise ConfigError("--rx-timeout-cycles", f"must be >= 1, got {args.rx_timeout_cycles}")
    if args.channel is not None and not args.channel.strip():
        raise ConfigError("--channel", "must not be empty")
    if args.controller is not None:
        if args.interface not in (None, "virtual"):
            raise ConfigError(
                "--controller",
                "an in-process controller runs in simulated time on the virtual bus: drop --interface",
            )
        if args.realtime:
            raise ConfigError("--realtime", "is for a real-time run against an external controller")
    else:
        if args.interface is None:
            raise ConfigError(
                "--interface",
                "give the bus of the external controller (e.g. --interface socketcan --channel can0), "
                "or --controller MODULE:OBJECT for an in-process one in simulated time",
            )
        if args.interface == "virtual":
            raise ConfigError(
                "--interface",
                "python-can's virtual bus reaches no other process: "
                "use --controller for an in-process controller",
            )


def _verdict_lines(result: Any) -> list[str]:
    lines = []
    for c in result.all_criteria:
        where = "plan" if c.step_index is None else f"{c.step_index + 1}. {c.step_name}"
        value = f"{c.value:.4g} {c.unit}".strip() if math.isfinite(c.value) else "undefined"
        verdict = {"pass": "pass", "fail": "FAIL", "n/a": "n/a"}[c.verdict]
        value = "-" if not c.applicable else value
        lines.append(f"{verdict:4}  {where[:44]:44}  {c.name:22} {value:>16}  {c.limit_text}")
        if not c.passed and c.detail:
            lines.append(f"      {c.detail}")
    return lines


def accept_command(args: argparse.Namespace) -> int:
    import dataclasses

    from hil_plant.acceptance.plan import load_plan
    from hil_plant.acceptance.runner import run_plan
    from hil_plant.acceptance.session import HilSession
    from hil_plant.config import resolve_shipped_file
    from hil_plant.progress import ProgressBar

    plan_path = resolve_shipped_file(args.plan, "acceptance", "acceptance plan")
    _check_args(args)
    plan = load_plan(plan_path)
    if args.config is not None:
        from hil_plant.config import load_config, resolve_config

        config = load_config(resolve_config(args.config))
        if config.rig.name != plan.plant:
            raise ConfigError("--config", f"is a {config.rig.name} config; the plan is for {plan.plant}")
        plan = dataclasses.replace(plan, config=config)
    simulated = args.controller is not None
    realtime = None
    if args.realtime:
        from hil_plant.runtime.realtime import RealtimeRequest, apply_realtime

        realtime = apply_realtime(RealtimeRequest())
        sys.stderr.write(realtime.summary() + "\n")
    progress = None if args.quiet else ProgressBar(sys.stderr, len(plan.steps))
    try:
        with HilSession(
            plan.config,
            controller=args.controller if simulated else None,
            simulated_time=simulated,
            interface="virtual" if simulated else args.interface,
            channel=args.channel,
            bitrate=args.bitrate,
            signal=plan.signal,
            rx_timeout_cycles=args.rx_timeout_cycles,
            log_dir=args.log,
            log_options=frame_log_kwargs(args),
        ) as session:
            result = run_plan(plan, session, progress)
            summary = session.close()
        result.summary = summary
    finally:
        if progress is not None:
            progress.close()
        if realtime is not None:
            realtime.restore()
    if args.report:
        from hil_plant.acceptance.report import write_plan_report

        write_plan_report(result, args.report, plots=not args.no_plots)
    if isinstance(result.summary, dict):
        from hil_plant.subcommands.human import run_warnings, write_warnings

        # the plant loop's own warnings (overruns, rejected frames, saturations), as run says them
        write_warnings(run_warnings(result.summary))
    if args.json:
        import json

        from hil_plant.acceptance.report import _json_safe

        data = result.as_dict()
        data["report"] = str(args.report) if args.report else None
        sys.stdout.write(json.dumps(_json_safe(data)) + "\n")
        sys.stdout.flush()
        return 0 if result.passed else 1
    if not args.quiet:
        sys.stdout.write("\n".join(_verdict_lines(result)) + "\n")
    verdict = "PASS" if result.passed else "FAIL"
    where = f" (report: {args.report})" if args.report else ""
    sys.stdout.write(f"{plan.name}: {verdict}: {result.criteria_count()}{where}\n")
    sys.stdout.flush()
    return 0 if result.passed else 1
