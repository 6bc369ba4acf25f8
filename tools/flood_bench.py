"""Flood the plant's receive path in real time and compare the loop's deadline statistics with an
unloaded run.

Three runs of the hst plant on hil_plant's virtual bus on the wall clock, each ``--duration``
seconds:

- unloaded: a controller node sends the valve command once per 1 ms cycle (its DBC cycle time);
- flooded: the same node sends it at 10x its cycle rate (10 authentic commands per cycle, the
  newest last), and a babbling node sends random frames on other IDs at the bus's frame limit,
  about 3,700 frames/s at 500 kbit/s; the plant's bus has its default receive filter
  (``bus.rx_filter: plant_ids``), so the babble is dropped by the bus and counted as filtered;
- flooded_unfiltered: the same flood with ``rx_filter: all``: every babble frame reaches the codec
  (counted as unknown IDs), the cost before receive filters.

Both nodes are in-process peers stepped after the plant's deadline-critical part, so their own
cost lands in housekeeping, not in the plant's compute time. The figures: lateness and compute
time of the plant's frames, the frames received per plant frame, and the flooded/unloaded ratio
of lateness p99 and compute mean (the goal: within 1.5x), for the filtered and the unfiltered
flood. ``--repeat N`` runs the three N times in turn (the machine's load drifts) and reports each
ratio's median; the load average at the start and the end is in the result.

    .venv/bin/python tools/flood_bench.py [--duration 10] [--repeat 3]

The last line on stdout is JSON with the runs and the ratios.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import random
import statistics
import sys
import time
from typing import Any

import can

from hil_plant.bus.codec import FrameCodec
from hil_plant.bus.virtual import VirtualBus
from hil_plant.config import load_config, resolve_config
from hil_plant.runtime.hooks import FrameHooks
from hil_plant.runtime.loop import PlantLoop
from hil_plant.runtime.settings import LoopSettings

COMMAND_RATE_FACTOR = 10
BABBLE_FRAMES_S = 3700.0
#: IDs the plant does not receive (dbc/hil_plant.dbc), so the babble is all unknown_id.
BABBLE_IDS = tuple(range(0x600, 0x700))


class CommandNode:
    """A controller node: ``per_frame`` authentic valve commands each plant frame, and babble."""

    def __init__(self, loop: PlantLoop, bus: can.BusABC, per_frame: int, babble_frames_s: float) -> None:
        self.bus = bus
        self.codec = FrameCodec(loop.settings.signal_map, tx_messages=("HstValveCmd",), rx_messages=())
        self.per_frame = per_frame
        self.babble_per_frame = babble_frames_s * loop.period_s
        self._babble_due = 0.0
        self.random = random.Random(1)
        self.commands_sent = 0
        self.babble_sent = 0
        self.last_value = 0.0
        # The newest command of the frame before: the one the plant's last frame decoded.
        self.previous_last_value = 0.0

    def __call__(self, t_s: float) -> None:
        self.previous_last_value = self.last_value
        for k in range(self.per_frame):
            # The newest command of the burst is the one that must be applied.
            self.last_value = 3.0 + 0.5 * ((int(t_s * 1000) + k) % 11)
            self.bus.send(self.codec.encode_message("HstValveCmd", {"valve_current_mA": self.last_value}))
            self.commands_sent += 1
        self._babble_due += self.babble_per_frame
        rng = self.random
        while self._babble_due >= 1.0:
            self._babble_due -= 1.0
            self.bus.send(
                can.Message(
                    arbitration_id=rng.choice(BABBLE_IDS), is_extended_id=False, data=rng.randbytes(8)
                )
            )
            self.babble_sent += 1
        # The plant's readings are not this node's business; keep its queue empty.
        while self.bus.recv(timeout=0.0) is not None:
            pass


class BurstCounter(FrameHooks):
    """Frames received per plant frame (the size of each RX drain)."""

    def __init__(self) -> None:
        self.max_burst = 0
        self.frames_with_rx = 0

    def on_rx_frames(self, t_s: float, frames: list[can.Message]) -> list[can.Message]:
        self.max_burst = max(self.max_burst, len(frames))
        self.frames_with_rx += bool(frames)
        return frames


def run_once(duration_s: float, flooded: bool, rx_filter: str = "plant_ids") -> dict[str, Any]:
    config = load_config(resolve_config("hst"))
    channel = f"hil_plant_flood_{os.getpid()}_{time.monotonic_ns()}"
    plant_bus = VirtualBus(channel=channel)
    node_bus = VirtualBus(channel=channel)
    hooks = BurstCounter()
    settings = dataclasses.replace(LoopSettings.from_config(config), rx_filter=rx_filter)
    loop = PlantLoop(config, plant_bus, hooks=hooks, settings=settings)
    node = CommandNode(
        loop, node_bus, COMMAND_RATE_FACTOR if flooded else 1, BABBLE_FRAMES_S if flooded else 0.0
    )
    loop.peers.append(node)
    try:
        loop.run(duration_s=duration_s)
        summary = loop.close()
    finally:
        plant_bus.shutdown()
        node_bus.shutdown()
    timing = summary["timing"]
    codec = summary["bus"]["codec"]
    return {
        "flooded": flooded,
        "rx_filter": rx_filter,
        "filtered_frames": summary["bus"]["rx_filter"]["filtered_frames"],
        "over_rate": summary["bus"]["rx_rate"]["over_rate"],
        "valve_cmd_x_cycle": summary["bus"]["rx_rate"]["messages"]["HstValveCmd"].get("x_cycle"),
        "frames": summary["frames"],
        "rx_frames": summary["bus"]["rx_frames"],
        "rx_frames_per_frame": round(summary["bus"]["rx_frames"] / max(1, summary["frames"]), 3),
        "rx_burst_max": hooks.max_burst,
        "commands_sent": node.commands_sent,
        "babble_sent": node.babble_sent,
        "accepted": codec["accepted"],
        "unknown_id": codec["unknown_id"],
        "rejected": codec["rejected"],
        "newest_command_applied": summary["final"]["commands"]["valve_current_mA"]
        == node.previous_last_value,
        "lateness_us": timing["lateness_us"],
        "compute_us": timing["compute_us"],
        "overruns": timing["overruns"],
        "state": summary["state"],
    }


def _ratio(base: dict[str, Any], loaded: dict[str, Any], section: str, key: str) -> float:
    value = float(base[section][key])
    return round(float(loaded[section][key]) / value, 3) if value > 0 else float("inf")


def _ratios(unloaded: dict[str, Any], flooded: dict[str, Any]) -> dict[str, float]:
    return {
        "ratio_lateness_p99": _ratio(unloaded, flooded, "lateness_us", "p99_us"),
        "ratio_lateness_p50": _ratio(unloaded, flooded, "lateness_us", "p50_us"),
        "ratio_compute_mean": _ratio(unloaded, flooded, "compute_us", "mean_us"),
        "ratio_compute_p99": _ratio(unloaded, flooded, "compute_us", "p99_us"),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=10.0, help="seconds per run (default 10)")
    parser.add_argument("--repeat", type=int, default=1, help="rounds of the three runs (default 1)")
    args = parser.parse_args(argv)
    load_start = os.getloadavg()
    rounds = []
    for _ in range(max(1, args.repeat)):
        unloaded = run_once(args.duration, flooded=False)
        flooded = run_once(args.duration, flooded=True)
        unfiltered = run_once(args.duration, flooded=True, rx_filter="all")
        rounds.append(
            {
                "unloaded": unloaded,
                "flooded": flooded,
                "flooded_unfiltered": unfiltered,
                "filtered": _ratios(unloaded, flooded),
                "unfiltered": _ratios(unloaded, unfiltered),
            }
        )

    def median(kind: str) -> dict[str, float]:
        keys = rounds[0][kind]
        return {key: round(statistics.median(r[kind][key] for r in rounds), 3) for key in keys}

    filtered = median("filtered")
    unfiltered = median("unfiltered")
    result = {
        "duration_s": args.duration,
        "repeat": len(rounds),
        "loadavg_start": [round(v, 2) for v in load_start],
        "loadavg_end": [round(v, 2) for v in os.getloadavg()],
        "rounds": rounds,
        **filtered,
        "unfiltered": unfiltered,
        "within_1_5x": filtered["ratio_lateness_p99"] <= 1.5 and filtered["ratio_compute_mean"] <= 1.5,
        "unfiltered_within_1_5x": unfiltered["ratio_lateness_p99"] <= 1.5
        and unfiltered["ratio_compute_mean"] <= 1.5,
        "newest_command_applied": all(
            r[k]["newest_command_applied"] for r in rounds for k in ("flooded", "flooded_unfiltered")
        ),
    }
    sys.stdout.write(json.dumps(result) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
