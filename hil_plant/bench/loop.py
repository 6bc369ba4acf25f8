"""``hil-plant bench loop``: what the full plant loop costs, against an empty deadline loop.

Measured in one process, one after the other, at 1 kHz and again at 2 kHz:

1. the empty deadline loop (``empty_loop_lateness``): what this machine's timer does with no work;
2. the full plant loop: the hst model on a python-can ``virtual`` bus, with the reference
   controller in another thread on its own virtual Bus (its own ``FixedRateScheduler`` on the
   wall clock, at its 1 ms command cycle, half a plant period out of phase so that the two threads
   do not contend for the interpreter at the same instant).

First it times the core of a frame (one solver step and one encoded frame) back to back and after
a sleep of one period, which shows how much slower this machine runs the same work when it wakes
up cold. Per rate it reports lateness p50/p99/max of both loops and the ratio of their p99s (timing on a
shared VM is only meaningful as such a ratio), the plant's compute time per frame (wake-up to the
last frame sent) p50/p99, overruns, and frames lost each way: frames one side sent that the other
neither received nor still had queued when the run ended. Targets: compute p99 <= 100 us at 1 kHz,
lateness p99 ratio <= 1.5, zero frames lost; the JSON says which were met.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import sys
import threading
import time
from typing import Any

__all__ = ["BENCH_RATES_HZ", "DEFAULT_DURATION_S", "plant_loop_bench", "run_loop_bench"]

DEFAULT_DURATION_S = 20.0
BENCH_RATES_HZ: tuple[float, ...] = (1000.0, 2000.0)
TARGET_COMPUTE_P99_US = 100.0
TARGET_LATENESS_RATIO = 1.5
# Time between setting up and frame 0, so both threads start on the same grid.
_START_DELAY_NS = 50_000_000


def _pick(stats: dict[str, Any]) -> dict[str, Any]:
    return {key: stats[key] for key in ("p50_us", "p99_us", "p99_9_us", "max_us")}


def _drain(bus: Any) -> int:
    """Frames still queued on ``bus`` (in flight when the run ended, not lost)."""
    count = 0
    while bus.recv(timeout=0.0) is not None:
        count += 1
    return count


def plant_loop_bench(rate_hz: float, duration_s: float, spin_ns: int = 0) -> dict[str, Any]:
    """The hst plant loop at ``rate_hz`` with the reference controller in another thread."""
    from hil_plant.bus.virtual import VirtualBus
    from hil_plant.config import load_config, resolve_config
    from hil_plant.controllers import ReferenceController
    from hil_plant.runtime.clock import WallClock
    from hil_plant.runtime.loop import PlantLoop
    from hil_plant.runtime.scheduler import FixedRateScheduler

    config = load_config(resolve_config("hst"))
    config = dataclasses.replace(config, solver=dataclasses.replace(config.solver, frame_s=1.0 / rate_hz))
    channel = f"hil_plant_bench_{os.getpid()}_{rate_hz:g}"
    plant_bus = VirtualBus(channel=channel)
    controller_bus = VirtualBus(channel=channel)
    try:
        controller = ReferenceController("hst", controller_bus)
        loop = PlantLoop(config, plant_bus, WallClock(spin_ns))
        controller_scheduler = FixedRateScheduler(round(controller.cycle_s * 1e9), WallClock(spin_ns))
        stop = threading.Event()
        start_ns = time.perf_counter_ns() + _START_DELAY_NS

        def controller_thread() -> None:
            controller_scheduler.start(start_ns + loop.period_ns // 2)
            while not stop.is_set():
                frame = controller_scheduler.wait()
                controller.step(frame.index * controller.cycle_s)
                controller_scheduler.frame_done()

        thread = threading.Thread(target=controller_thread, name="reference-controller", daemon=True)
        thread.start()
        try:
            loop.run(duration_s=duration_s, start_ns=start_ns)
        finally:
            stop.set()
            thread.join(timeout=5.0)
        summary = loop.summary()
        in_flight_to_plant = _drain(plant_bus)
        # The controller reads what is queued for it; count it as received, not lost.
        before = controller.frames_received
        controller.poll()
        in_flight_to_controller = controller.frames_received - before
        plant_codec = summary["bus"]["codec"]
        timing = summary["timing"]
        frames = {
            "controller_sent": controller.frames_sent,
            "plant_received": loop.rx_frames,
            "in_flight_to_plant": in_flight_to_plant,
            "lost_controller_to_plant": controller.frames_sent - loop.rx_frames - in_flight_to_plant,
            "plant_sent": loop.tx_frames,
            "controller_received": before,
            "in_flight_to_controller": in_flight_to_controller,
            "lost_plant_to_controller": loop.tx_frames - controller.frames_received,
            "plant_rejected": plant_codec["rejected"],
            "plant_counter_jumps": plant_codec["counter_jump"],
            "controller_rejected": controller.codec.counters.rejected,
            "send_errors": loop.tx_errors + controller.send_errors,
        }
        controller_stats = controller_scheduler.stats
        return {
            "rate_hz": rate_hz,
            "frames_run": timing["lateness_us"]["count"],
            "lateness_us": _pick(timing["lateness_us"]),
            "compute_us": _pick(timing["compute_us"]),
            "housekeeping_us": _pick(timing["housekeeping_us"]),
            "overruns": timing["overruns"],
            "skipped_frames": timing["skipped_frames"],
            "rx_timeouts": summary["supervision"]["rx_timeouts"],
            "safe_entries": summary["supervision"]["safe_entries"],
            "state": summary["state"],
            "speed_rad_s": summary["final"]["readings"].get("speed_rad_s"),
            "setpoint_rad_s": controller.setpoint,
            "frames": frames,
            "controller_thread": {
                "lateness_us": _pick(controller_stats.lateness.as_dict()),
                "compute_us": _pick(controller_stats.compute.as_dict()),
                "overruns": controller_stats.overruns,
            },
        }
    finally:
        plant_bus.shutdown()
        controller_bus.shutdown()


def frame_work_probe(period_s: float, samples: int = 2000) -> dict[str, float]:
    """The core of a plant frame (one solver step, one feedback frame encoded), timed back to back
    and after sleeping one period: what waking up from a sleep alone costs this machine's caches.

    On a VM whose idle vCPU is descheduled the second figure is several times the first, and the
    plant loop's compute time is measured in that condition.
    """
    import numpy as np

    from hil_plant.bus.codec import PlantCodec
    from hil_plant.bus.plant_maps import default_signal_map
    from hil_plant.config import load_config, resolve_config
    from hil_plant.solver.simulate import Solver, steady_state

    config = load_config(resolve_config("hst"))
    model = config.model
    u = model.input_vector(config.initial_inputs)
    x = steady_state(model, config.params, u)
    solver = Solver(model, config.params, config.solver.frame_s, config.solver.substeps)
    codec = PlantCodec(default_signal_map("hst"))
    names = model.output_names

    def work() -> None:
        solver.step(x, u)
        codec.encode(dict(zip(names, solver.readings(x, u).tolist(), strict=True)), ("HstFeedbackFast",))

    result: dict[str, float] = {}
    for label, sleep_s in (("back_to_back", 0.0), ("after_sleep", period_s)):
        durations = np.empty(samples)
        for sample in range(samples):
            if sleep_s:
                time.sleep(sleep_s)
            began = time.perf_counter_ns()
            work()
            durations[sample] = time.perf_counter_ns() - began
        result[f"{label}_p50_us"] = round(float(np.percentile(durations, 50)) / 1e3, 3)
        result[f"{label}_p99_us"] = round(float(np.percentile(durations, 99)) / 1e3, 3)
    return result


def run_loop_bench(args: argparse.Namespace) -> dict[str, Any]:
    """Both loops at every rate (module docstring); the JSON-ready result."""
    from hil_plant.bench.empty_loop import empty_loop_lateness
    from hil_plant.errors import ConfigError
    from hil_plant.runtime.clock import WallClock
    from hil_plant.runtime.realtime import RealtimeRequest, apply_realtime

    duration_s = float(args.duration) if args.duration is not None else DEFAULT_DURATION_S
    if not duration_s > 0:
        raise ConfigError("--duration", f"must be > 0 seconds, got {duration_s:g}")
    try:
        rates = tuple(float(part) for part in str(getattr(args, "rates", "1000,2000")).split(","))
    except ValueError:
        raise ConfigError(
            "--rates", f"expected numbers in Hz separated by commas, got {args.rates!r}"
        ) from None
    if not rates or any(not 10.0 <= rate <= 20_000.0 for rate in rates):
        raise ConfigError("--rates", "each rate must be within 10..20000 Hz")
    spin_ns = round(float(getattr(args, "spin_us", 0.0)) * 1e3)
    if spin_ns < 0:
        raise ConfigError("--spin-us", "must be >= 0")
    realtime = apply_realtime(RealtimeRequest()) if getattr(args, "realtime", False) else None
    if realtime is not None:
        sys.stderr.write(realtime.summary() + "\n")
    results: list[dict[str, Any]] = []
    try:
        probe = frame_work_probe(1.0 / rates[0])
        sys.stderr.write(
            f"frame work (step + encode): back to back p50 {probe['back_to_back_p50_us']:.1f} us, "
            f"after a {1e3 / rates[0]:g} ms sleep p50 {probe['after_sleep_p50_us']:.1f} us\n"
        )
        for rate_hz in rates:
            empty = empty_loop_lateness(rate_hz, duration_s, WallClock(spin_ns)).as_dict()
            plant = plant_loop_bench(rate_hz, duration_s, spin_ns)
            empty_p99 = empty["lateness_us"]["p99_us"]
            ratio = plant["lateness_us"]["p99_us"] / empty_p99 if empty_p99 > 0 else None
            frames = plant["frames"]
            lost = frames["lost_controller_to_plant"] + frames["lost_plant_to_controller"]
            targets: dict[str, bool | None] = {
                "lateness_p99_ratio_le_1_5": ratio is not None and ratio <= TARGET_LATENESS_RATIO,
                "zero_frames_lost": lost == 0,
            }
            if rate_hz == 1000.0:
                targets["compute_p99_le_100_us"] = plant["compute_us"]["p99_us"] <= TARGET_COMPUTE_P99_US
            result = {
                "rate_hz": rate_hz,
                "empty_loop": {
                    "lateness_us": _pick(empty["lateness_us"]),
                    "overruns": empty["overruns"],
                    "frames": empty["frames"],
                },
                "plant_loop": plant,
                "lateness_p99_ratio": round(ratio, 3) if ratio is not None else None,
                "frames_lost": lost,
                "targets": targets,
            }
            results.append(result)
            sys.stderr.write(
                f"{rate_hz:g} Hz: lateness p99 empty {empty_p99:.1f} us, plant "
                f"{plant['lateness_us']['p99_us']:.1f} us (ratio {result['lateness_p99_ratio']}); "
                f"compute p50 {plant['compute_us']['p50_us']:.1f} us, p99 "
                f"{plant['compute_us']['p99_us']:.1f} us; overruns {plant['overruns']}; "
                f"frames lost {lost}\n"
            )
    finally:
        if realtime is not None:
            realtime.restore()
    return {
        "bench": "loop",
        "plant": "hst",
        "duration_s": duration_s,
        "spin_us": spin_ns / 1e3,
        "machine": {
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "platform": platform.platform(),
        },
        "realtime": realtime.as_dict() if realtime is not None else None,
        "frame_work_us": probe,
        "rates": results,
    }
