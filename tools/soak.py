"""Soak the plant loop: a long run of the hst plant closed by the reference controller on a virtual
bus, in real time (default) or in simulated time (``--simulated-time``).

A peer samples the process's resident memory from ``/proc/self/statm`` every ``--rss-every-s`` of
plant time. At the end the figures: plant time against wall time (drift), RSS after warm-up and at
the end (growth), frames lost between the nodes (controller sent vs plant received, plant sent vs
controller received; frames still queued on the bus when the run ended count as in flight, not
lost), and the loop's lateness statistics, for the whole run and per window of ``--window-s`` of
plant time (default 5 min: p50, p99 and max lateness, overruns and skipped frames in each), so a
slow leak or a growing tail shows as a trend, not hidden in one percentile of the hour.

    .venv/bin/python tools/soak.py --real-time 3600          # an hour in real time
    .venv/bin/python tools/soak.py --duration 600            # 10 min real time
    .venv/bin/python tools/soak.py --duration 3600 --simulated-time

The last line on stdout is JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from hil_plant.bus.virtual import VirtualBus
from hil_plant.config import load_config, resolve_config
from hil_plant.controllers import ReferenceController
from hil_plant.runtime.clock import Clock, SimulatedClock, WallClock
from hil_plant.runtime.loop import PlantLoop, csv_header
from hil_plant.runtime.recorder import RunRecorder
from hil_plant.runtime.stats import DurationHistogram, SchedulerStats

PAGE_BYTES = os.sysconf("SC_PAGE_SIZE")
#: Plant time after which the memory counts as warmed up (caches, histograms, first log buffers).
WARM_UP_S = 30.0


def rss_bytes() -> int:
    """Resident set size of this process (second field of /proc/self/statm, in pages)."""
    with open("/proc/self/statm", encoding="ascii") as handle:
        return int(handle.read().split()[1]) * PAGE_BYTES


class RssSampler:
    """A loop peer that samples the RSS every ``every_s`` of plant time."""

    def __init__(self, every_s: float) -> None:
        self.every_s = every_s
        self.samples: list[tuple[float, int]] = []
        self._next_s = 0.0

    def __call__(self, t_s: float) -> None:
        if t_s >= self._next_s:
            self._next_s = t_s + self.every_s
            self.samples.append((t_s, rss_bytes()))

    def growth_after(self, warm_up_s: float) -> tuple[int, int]:
        """(RSS at the first sample after warm-up, RSS at the last sample), in bytes."""
        warm = [rss for t_s, rss in self.samples if t_s >= warm_up_s] or [rss for _, rss in self.samples]
        return warm[0], warm[-1]


class WindowSampler:
    """A loop peer that closes a window of the scheduler's figures every ``every_s`` of plant time:
    lateness percentiles, overruns and skipped frames since the window's start."""

    def __init__(self, every_s: float) -> None:
        self.every_s = every_s
        self.stats: SchedulerStats | None = None  # the loop's, set once the loop exists
        self.windows: list[dict[str, Any]] = []
        self._start_s = 0.0
        self._lateness = DurationHistogram()
        self._overruns = 0
        self._skipped = 0

    def __call__(self, t_s: float) -> None:
        if self.stats is not None and t_s >= self._start_s + self.every_s:
            self.close(t_s)

    def close(self, t_s: float) -> None:
        """End the window running at plant time ``t_s`` (also the last, partial one)."""
        stats = self.stats
        if stats is None or t_s <= self._start_s:
            return
        window = stats.lateness.since(self._lateness)
        self.windows.append(
            {
                "from_s": round(self._start_s, 3),
                "to_s": round(t_s, 3),
                "frames": window.count,
                "lateness_p50_us": round(window.percentile_us(50.0), 1),
                "lateness_p99_us": round(window.percentile_us(99.0), 1),
                "lateness_max_us": round(window.max_ns / 1e3, 1),
                "overruns": stats.overruns - self._overruns,
                "skipped_frames": stats.skipped_frames - self._skipped,
            }
        )
        self._start_s = t_s
        self._lateness = stats.lateness.copy()
        self._overruns = stats.overruns
        self._skipped = stats.skipped_frames


def soak(
    duration_s: float,
    simulated_time: bool = False,
    log_dir: str | None = None,
    rss_every_s: float = 1.0,
    warm_up_s: float = WARM_UP_S,
    window_s: float = 300.0,
) -> dict[str, Any]:
    """Run the soak; the figures (module docstring)."""
    config = load_config(resolve_config("hst"))
    channel = f"hil_plant_soak_{os.getpid()}_{time.monotonic_ns()}"
    plant_bus = VirtualBus(channel=channel)
    controller_bus = VirtualBus(channel=channel)
    controller = ReferenceController(config.model.name, controller_bus)
    sampler = RssSampler(rss_every_s)
    windows = WindowSampler(window_s)
    clock: Clock = SimulatedClock() if simulated_time else WallClock()
    recorder = RunRecorder(log_dir, csv_header(config.model), channel="vcan0") if log_dir else None
    loop = PlantLoop(config, plant_bus, clock, peers=[controller, sampler, windows], recorder=recorder)
    windows.stats = loop.scheduler.stats
    wall_began = time.monotonic()
    try:
        loop.run(duration_s=duration_s)
        wall_s = time.monotonic() - wall_began
        windows.close(loop.pipeline.next_index * loop.period_s)
        summary = loop.close()
        # Commands the controller sent in the last frame are still queued for the plant.
        in_flight_to_plant = 0
        while plant_bus.recv(timeout=0.0) is not None:
            in_flight_to_plant += 1
    finally:
        plant_bus.shutdown()
        controller_bus.shutdown()
    ctrl = controller.summary()
    plant_codec = summary["bus"]["codec"]
    rss_warm, rss_end = sampler.growth_after(warm_up_s)
    plant_time_s = summary["plant_time_s"]
    lost_to_plant = ctrl["frames_sent"] - plant_codec["received"] - in_flight_to_plant
    lost_to_controller = summary["bus"]["tx_frames"] - ctrl["frames_received"]
    timing = summary["timing"]
    return {
        "duration_s": duration_s,
        "simulated_time": simulated_time,
        "frames": summary["frames"],
        "plant_time_s": plant_time_s,
        "wall_s": round(wall_s, 3),
        "drift_s": round(plant_time_s - wall_s, 6) if not simulated_time else None,
        # Every grid frame is either run or skipped by an overrun; lost plant time is counted apart.
        "frames_vs_plant_time_ok": abs(
            (summary["frames"] + timing["skipped_frames"]) * loop.period_s - summary["frame_time_s"]
        )
        < 1e-6
        and abs(summary["frame_time_s"] - timing["lost_frames"] * loop.period_s - plant_time_s) < 1e-6,
        "rss_warm_MB": round(rss_warm / 1e6, 3),
        "rss_end_MB": round(rss_end / 1e6, 3),
        "rss_growth_MB": round((rss_end - rss_warm) / 1e6, 3),
        "rss_samples": len(sampler.samples),
        "controller_sent": ctrl["frames_sent"],
        "plant_received": plant_codec["received"],
        "in_flight_to_plant": in_flight_to_plant,
        "plant_sent": summary["bus"]["tx_frames"],
        "controller_received": ctrl["frames_received"],
        "frames_lost": lost_to_plant + lost_to_controller,
        "rejected_by_plant": plant_codec["rejected"],
        "rx_errors": summary["bus"]["rx_errors"],
        "tx_errors": summary["bus"]["tx_errors"],
        "lateness_us": timing["lateness_us"],
        "compute_us": timing["compute_us"],
        "overruns": timing["overruns"],
        "skipped_frames": timing["skipped_frames"],
        "windows": windows.windows,
        "lost_frames": timing["lost_frames"],
        "state": summary["state"],
        "internal_errors": summary["problems"]["internal_errors"],
        "summary_keys": sorted(summary),
        "log": str(Path(log_dir)) if log_dir else None,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=600.0, help="plant seconds (default 600)")
    parser.add_argument(
        "--real-time", type=float, metavar="S", help="S plant seconds in real time (the same as --duration S)"
    )
    parser.add_argument("--simulated-time", action="store_true")
    parser.add_argument("--log", metavar="DIR")
    parser.add_argument(
        "--window-s", type=float, default=300.0, help="plant seconds of each lateness window (default 300)"
    )
    args = parser.parse_args(argv)
    if args.real_time is not None and args.simulated_time:
        parser.error("--real-time and --simulated-time exclude each other")
    duration_s = args.real_time if args.real_time is not None else args.duration
    if duration_s <= 0 or args.window_s <= 0:
        parser.error("--duration, --real-time and --window-s must be positive")
    result = soak(duration_s, args.simulated_time, args.log, window_s=args.window_s)
    for window in result["windows"]:
        sys.stderr.write(
            "  {from_s:7.0f}-{to_s:7.0f} s  frames {frames:8d}  late p50 {lateness_p50_us:7.1f} us  "
            "p99 {lateness_p99_us:7.1f} us  max {lateness_max_us:8.1f} us  overruns {overruns:5d}  "
            "skipped {skipped_frames:5d}\n".format(**window)
        )
    sys.stdout.write(json.dumps(result) + "\n")
    return 0 if result["frames_lost"] == 0 and result["internal_errors"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
