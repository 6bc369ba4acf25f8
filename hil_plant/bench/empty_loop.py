"""Baseline benchmark: the lateness of an empty deadline loop on this machine.

``hil-plant bench loop`` runs the plant loop and this empty loop in one process and reports the two
side by side: timing on a shared VM is noisy, so the plant loop's lateness means something only as a
ratio to what the same machine does with no work at all.

Run it alone with ``python -m hil_plant.bench.empty_loop --rate-hz 1000 --duration-s 5 [--realtime]``;
the last line printed is the JSON summary.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from hil_plant.runtime.clock import Clock, WallClock
from hil_plant.runtime.realtime import RealtimeRequest, apply_realtime
from hil_plant.runtime.scheduler import FixedRateScheduler
from hil_plant.runtime.stats import SchedulerStats

__all__ = ["empty_loop_lateness", "main"]


def empty_loop_lateness(rate_hz: float, duration_s: float, clock: Clock | None = None) -> SchedulerStats:
    """Run a deadline loop with no work at ``rate_hz`` for ``duration_s`` of clock time.

    The loop stops at the first deadline at or past ``duration_s`` after the start, so skipped
    deadlines shorten the number of frames rather than lengthen the run. ``clock`` defaults to a new
    :class:`WallClock`; a :class:`SimulatedClock` makes it instant and deterministic.
    """
    if duration_s <= 0:
        raise ValueError(f"duration_s must be > 0, got {duration_s}")
    scheduler = FixedRateScheduler.from_rate_hz(rate_hz, WallClock() if clock is None else clock)
    n_deadlines = max(1, round(duration_s * 1e9 / scheduler.period_ns))
    while True:
        frame = scheduler.wait()
        scheduler.frame_done()
        if frame.index + 1 >= n_deadlines:
            break
    return scheduler.stats


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m hil_plant.bench.empty_loop", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--rate-hz", type=float, default=1000.0)
    parser.add_argument("--duration-s", type=float, default=5.0)
    parser.add_argument(
        "--realtime", action="store_true", help="SCHED_FIFO, mlockall, gc off, 1 ns timer slack"
    )
    args = parser.parse_args(argv)
    report = apply_realtime(RealtimeRequest()) if args.realtime else None
    try:
        stats = empty_loop_lateness(args.rate_hz, args.duration_s)
    finally:
        if report is not None:
            report.restore()
    result = {"bench": "empty_loop", "rate_hz": args.rate_hz, "duration_s": args.duration_s}
    if report is not None:
        sys.stdout.write(report.summary() + "\n")
        result["realtime"] = report.as_dict()
    sys.stdout.write(stats.summary() + "\n")
    result["stats"] = stats.as_dict()
    sys.stdout.write(json.dumps(result) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
