"""What a person reads after a command: a short summary on stdout, warnings on stderr, JSON on request.

Every command that has a machine summary prints it as one JSON line only with ``--json`` (programs
and tests read that line); by default it prints a few lines a person reads at a glance: how many
frames, whether the rate held, overruns and skipped frames, the final state and readings, the
faults that fired with their plant times, where the logs are. The warnings that matter are one line
each on stderr, with or without ``--json``: overruns above ``OVERRUN_WARN_FRACTION`` of the
frames, skipped frames, saturated signals, rejected frames.

The formatting lives here, once; each command hands its summary dict to ``report``.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from typing import Any, TextIO

__all__ = [
    "OVERRUN_WARN_FRACTION",
    "add_json_option",
    "report",
    "reproduce_lines",
    "run_lines",
    "run_warnings",
    "simulate_lines",
    "simulate_warnings",
    "write_warnings",
]

#: Overruns above this share of the frames are worth a warning (below, the p99 lateness says enough).
OVERRUN_WARN_FRACTION = 0.001
#: Fault events a run summary lists before it says "... N more".
MAX_FAULT_LINES = 12


def add_json_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--json", action="store_true", help="print the summary as one JSON line (for programs) instead"
    )


def report(
    args: argparse.Namespace,
    summary: dict[str, Any],
    lines: Callable[[dict[str, Any]], Sequence[str]],
    warnings: Callable[[dict[str, Any]], Sequence[str]] | None = None,
    out: TextIO | None = None,
    err: TextIO | None = None,
) -> None:
    """Warnings on ``err``, one line each; then the summary on ``out``: ``lines``, or JSON with ``--json``."""
    out = out if out is not None else sys.stdout
    write_warnings(warnings(summary) if warnings is not None else (), err)
    if getattr(args, "json", False):
        out.write(json.dumps(summary) + "\n")
    else:
        out.write("".join(f"{line}\n" for line in lines(summary)))
    out.flush()


def write_warnings(warnings: Sequence[str], err: TextIO | None = None) -> None:
    """Each warning as a ``warning:`` line of its own on ``err`` (stderr)."""
    err = err if err is not None else sys.stderr
    for warning in warnings:
        err.write(f"warning: {warning}\n")
    err.flush()


def _number(value: Any, digits: int = 2) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        # a load resistance of 5e9 N s/m^5 reads better in powers of ten than in fixed point
        return f"{value:.{digits}f}" if abs(value) < 1e5 else f"{value:.3g}"
    return str(value)


def _readings_line(readings: dict[str, Any], skip: Sequence[str] = ()) -> str:
    return ", ".join(f"{name} {_number(value)}" for name, value in readings.items() if name not in skip)


def _fault_lines(events: Sequence[dict[str, Any]]) -> list[str]:
    lines = []
    for event in events[:MAX_FAULT_LINES]:
        what = event.get("event", "?")
        label = event.get("id") or ""
        target = f" on {event['target']}" if event.get("target") else ""
        reason = f" ({event['reason']})" if event.get("reason") else ""
        lines.append(f"  t {float(event.get('t_s', 0.0)):8.3f} s  {what:<9} {label}{target}{reason}")
    if len(events) > MAX_FAULT_LINES:
        lines.append(f"  ... {len(events) - MAX_FAULT_LINES} more in the JSON summary (--json)")
    return lines


# Status columns the loop adds to the readings: the state and counters, said elsewhere in the summary.
_STATUS_READINGS = ("plant_state", "rx_timeout", "overrun_count", "active_faults")


def run_lines(summary: dict[str, Any]) -> list[str]:
    """``hil-plant run`` (and anything built on ``PlantLoop.summary()``), for a person."""
    timing = summary.get("timing", {})
    frames = int(summary.get("frames", 0))
    plant_s = float(summary.get("plant_time_s", 0.0))
    wall_s = float(summary.get("wall_s", 0.0))
    rate_hz = float(summary.get("rate_hz", 0.0))
    run = summary.get("run", {})
    lines = [f"{summary.get('plant')}: {frames} frames, {plant_s:.3f} s of plant time at {rate_hz:g} Hz"]
    if run.get("simulated_time"):
        speed = f", {plant_s / wall_s:.1f}x real time" if wall_s > 0 else ""
        lines.append(f"  clock: simulated (lockstep), {wall_s:.2f} s wall{speed}")
    else:
        achieved = frames / wall_s if wall_s > 0 else 0.0
        late = timing.get("lateness_us", {})
        lines.append(
            f"  rate: {achieved:.0f} Hz achieved over {wall_s:.2f} s wall, lateness p99 "
            f"{_number(late.get('p99_us'), 1)} us, max {_number(late.get('max_us'), 1)} us"
        )
    overruns = int(timing.get("overruns", 0))
    skipped = int(timing.get("skipped_frames", 0))
    flag = "  <-- see the warnings" if overruns or skipped else ""
    lines.append(f"  overruns: {overruns}, skipped frames: {skipped}{flag}")
    state = summary.get("state")
    reason = f" ({summary['fault_reason']})" if summary.get("fault_reason") else ""
    changes = int(summary.get("state_changes_total", 0))
    lines.append(f"  final state: {state}{reason}, {changes} state change(s)")
    final = summary.get("final", {})
    if final.get("commands"):
        lines.append(f"  commands: {_readings_line(final['commands'])}")
    if final.get("readings"):
        lines.append(f"  readings: {_readings_line(final['readings'], _STATUS_READINGS)}")
    bus = summary.get("bus", {})
    if bus:
        codec = bus.get("codec", {})
        supervision = summary.get("supervision", {})
        lines.append(
            f"  bus: {bus.get('interface')} {bus.get('channel')}: rx {bus.get('rx_frames', 0)}, "
            f"tx {bus.get('tx_frames', 0)}, rejected {codec.get('rejected', 0)}, "
            f"rx timeouts {supervision.get('rx_timeouts', 0)}, bus losses {bus.get('losses', 0)}"
        )
    events = summary.get("fault_events") or []
    if events:
        lines.append(f"  faults: {len(events)} event(s)")
        lines.extend(_fault_lines(events))
    log = summary.get("log")
    if log:
        where = [p for p in (log.get("folder"), log.get("frames")) if p]
        lines.append(
            f"  logs: {', '.join(where)} ({log.get('frames_logged', 0)} frames, {log.get('rows', 0)} rows)"
        )
    return lines


def run_warnings(summary: dict[str, Any]) -> list[str]:
    """The warnings of a loop run's summary that a person must not miss."""
    warnings = []
    timing = summary.get("timing", {})
    frames = int(summary.get("frames", 0))
    overruns = int(timing.get("overruns", 0))
    if frames and overruns / frames > OVERRUN_WARN_FRACTION:
        warnings.append(
            f"timing: {overruns} overruns in {frames} frames ({100 * overruns / frames:.2f} %, above "
            f"{100 * OVERRUN_WARN_FRACTION:g} %): frame deadlines were missed; "
            "try --realtime or a lower --rate-hz"
        )
    skipped = int(timing.get("skipped_frames", 0))
    if skipped:
        warnings.append(f"timing: {skipped} frames skipped (the loop fell behind and dropped them)")
    codec = summary.get("bus", {}).get("codec", {})
    saturated = {name: n for name, n in codec.get("saturations", {}).items() if n}
    if saturated:
        listed = ", ".join(f"{name} {n}x" for name, n in saturated.items())
        warnings.append(f"codec: signals saturated at their DBC range: {listed}")
    rejected = int(codec.get("rejected", 0))
    if rejected:
        from hil_plant.bus.codec import CodecCounters

        # the counters that make up "rejected": every RX outcome but accepted and unknown_id
        reasons = [r for r in CodecCounters.RX_FIELDS if r not in ("accepted", "unknown_id")]
        why = ", ".join(f"{r} {codec[r]}" for r in reasons if codec.get(r))
        warnings.append(f"codec: {rejected} received frames rejected ({why})")
    supervision = summary.get("supervision") or {}
    timeouts = int(supervision.get("rx_timeouts", 0))
    if timeouts:
        # each one put the plant in its safe state: a controller that is late, lost or too slow for
        # the DBC's cycle times, which a run that ends Running again would otherwise hide
        safe = int(supervision.get("safe_entries", 0))
        limits = ", ".join(f"{m} {n}" for m, n in (supervision.get("timeout_frames") or {}).items())
        warnings.append(
            f"supervision: {timeouts} RX timeouts, {safe} entries into the safe state"
            + (f" (timeout after frames: {limits})" if limits else "")
            + "; check the controller's cycle time against the DBC's (hil-plant dbc)"
        )
    log = summary.get("log") or {}
    if log.get("errors"):
        warnings.append(f"log: recording stopped after a write error: {log.get('last_error')}")
    return warnings


def simulate_lines(summary: dict[str, Any]) -> list[str]:
    """``hil-plant simulate``, for a person."""
    frames = int(summary.get("frames", 0))
    simulated_s = float(summary.get("simulated_s", 0.0))
    wall_s = float(summary.get("wall_s", 0.0))
    speed = f", {simulated_s / wall_s:.3g}x real time" if wall_s > 0 else ""
    lines = [
        f"{summary.get('plant')}: {frames} frames, {simulated_s:g} s simulated in {wall_s:.2f} s wall{speed}",
        f"  refined frames (redone with more sub-steps): {summary.get('refined_frames', 0)}",
    ]
    faults = summary.get("faults")
    if faults:
        events = faults.get("events") or []
        lines.append(f"  faults: {faults.get('script')}: {len(events)} event(s)")
        lines.extend(_fault_lines(events))
    lines.append(f"  written: {summary.get('out')}")
    return lines


def simulate_warnings(summary: dict[str, Any]) -> list[str]:
    faults = summary.get("faults") or {}
    warnings = []
    if faults.get("non_finite_commands"):
        warnings.append(f"faults: {faults['non_finite_commands']} non-finite commands replaced")
    if faults.get("errors"):
        warnings.append(f"faults: {faults['errors']} fault errors (see --json)")
    return warnings


def reproduce_lines(summary: dict[str, Any]) -> list[str]:
    """``hil-plant reproduce``, for a person."""
    return [
        f"{summary.get('figures')} figures and {summary.get('rows')} stated numbers in {summary.get('out')} "
        f"({summary.get('wall_s')} s)",
        f"  agrees with the paper: yes {summary.get('yes')}, partly {summary.get('partly')}, "
        f"no {summary.get('no')}",
        f"  report: {summary.get('report')}",
    ]
