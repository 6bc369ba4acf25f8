"""Soak the plant loop: a long run of the hst plant closed by the reference controller on a virtual
bus, in real time (default) or in simulated time (``--simulated-time``).

A peer samples the process's resident memory from ``/proc/self/statm`` every ``--rss-every-s`` of
plant time. At the end the figures: plant time against wall time (drift), RSS after warm-up and at
the end (growth), frames lost between the nodes (controller sent vs plant received, plant sent vs
controller received; frames still queued on the bus when the run ended count as in flight, not
lost), and the loop's lateness statistics.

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


def soak(
    duration_s: float,
    simulated_time: bool = False,
    log_dir: str | None = None,
    rss_every_s: float = 1.0,
    warm_up_s: float = WARM_UP_S,
) -> dict[str, Any]:
    """Run the soak; the figures (module docstring)."""
    config = load_config(resolve_config("hst"))
    channel = f"hil_plant_soak_{os.getpid()}_{time.monotonic_ns()}"
    plant_bus = VirtualBus(channel=channel)
    controller_bus = VirtualBus(channel=channel)
    controller = ReferenceController(config.model.name, controller_bus)
    sampler = RssSampler(rss_every_s)
    clock: Clock = SimulatedClock() if simulated_time else WallClock()
    recorder = RunRecorder(log_dir, csv_header(config.model), channel="vcan0") if log_dir else None
    loop = PlantLoop(config, plant_bus, clock, peers=[controller, sampler], recorder=recorder)
    wall_began = time.monotonic()
    try:
        loop.run(duration_s=duration_s)
        wall_s = time.monotonic() - wall_began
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
        "lost_frames": timing["lost_frames"],
        "state": summary["state"],
        "internal_errors": summary["problems"]["internal_errors"],
        "summary_keys": sorted(summary),
        "log": str(Path(log_dir)) if log_dir else None,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=600.0, help="plant seconds (default 600)")
    parser.add_argument("--simulated-time", action="store_true")
    parser.add_argument("--log", metavar="DIR")
    args = parser.parse_args(argv)
    result = soak(args.duration, args.simulated_time, args.log)
    sys.stdout.write(json.dumps(result) + "\n")
    return 0 if result["frames_lost"] == 0 and result["internal_errors"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
