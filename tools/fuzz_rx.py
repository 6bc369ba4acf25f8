"""Fuzz the plant's receive path: generated frames through the real PlantLoop in simulated time.

Frames of every shape a CAN bus (or a broken node) can produce go onto the loop's virtual bus from
a second node, a batch before every plant frame: random standard and extended IDs, remote and error
frames, every DLC on the plant's own IDs (and DLCs that disagree with the data length), CAN FD
frames up to 64 bytes, random payloads on the plant's IDs, authentic frames (alive counter and CRC
right) and authentic frames with one bit flipped. The loop decodes and supervises them as on a
bench. At the end every frame must be counted exactly once in the codec counters (and in the
loop's rx_frames), nothing may have been raised inside the loop, and the plant state must be
finite after every frame.

    .venv/bin/python tools/fuzz_rx.py --frames 100000 [--plant hst|cylinder] [--seed 1]

The last line on stdout is JSON: frames, per-counter totals, time, finite.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import random
import sys
import time
from collections.abc import Iterator
from typing import Any

import can
import numpy as np

from hil_plant.bus.codec import FrameCodec
from hil_plant.bus.signal_map import SignalMap
from hil_plant.bus.virtual import VirtualBus
from hil_plant.config import load_config, resolve_config
from hil_plant.runtime.clock import SimulatedClock
from hil_plant.runtime.loop import PlantLoop
from hil_plant.runtime.settings import LoopSettings

#: Frames put on the bus before each plant frame: a heavy, bursty load on the drain.
FRAMES_PER_PLANT_FRAME = 50
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


class FrameFuzzer:
    """Random frames aimed at the plant's receive path (module docstring)."""

    def __init__(self, signal_map: SignalMap, rx_messages: tuple[str, ...], seed: int) -> None:
        self.random = random.Random(seed)
        self.signal_map = signal_map
        self.messages = [signal_map.dbc.message(name) for name in rx_messages]
        # An authentic sender of every message the plant receives (alive counter, CRC).
        self.sender = FrameCodec(signal_map, tx_messages=rx_messages, rx_messages=())
        self.kinds_made: dict[str, int] = {}

    def _payload(self, length: int) -> bytes:
        return self.random.randbytes(length)

    def _authentic(self) -> can.Message:
        rng = self.random
        message = rng.choice(self.messages)
        values: dict[str, float] = {}
        for ref in self.signal_map.signals_of_message(message.name):
            if ref.canonical_name == "bench_command":
                # Mostly Run: a Pause or Reset every frame would leave little for the model to do.
                values[ref.canonical_name] = rng.choice((ref.minimum, ref.maximum, 1.0, 1.0, 1.0))
            else:
                values[ref.canonical_name] = rng.uniform(ref.minimum, ref.maximum)
        return self.sender.encode_message(message.name, values)

    def frame(self) -> can.Message:
        rng = self.random
        kind = rng.choice(
            (
                "random_std",
                "random_ext",
                "remote",
                "error",
                "every_dlc",
                "dlc_mismatch",
                "fd",
                "random_payload",
                "authentic",
                "bit_flip",
                "bit_flip",
                "id_type_swap",
            )
        )
        self.kinds_made[kind] = self.kinds_made.get(kind, 0) + 1
        known = rng.choice(self.messages)
        if kind == "random_std":
            return can.Message(
                arbitration_id=rng.randrange(0x800),
                is_extended_id=False,
                data=self._payload(rng.randint(0, 8)),
            )
        if kind == "random_ext":
            return can.Message(
                arbitration_id=rng.randrange(1 << 29),
                is_extended_id=True,
                data=self._payload(rng.randint(0, 8)),
            )
        if kind == "remote":
            return can.Message(
                arbitration_id=known.frame_id,
                is_extended_id=known.is_extended_frame,
                is_remote_frame=True,
                dlc=rng.randint(0, 8),
            )
        if kind == "error":
            return can.Message(
                arbitration_id=rng.randrange(0x800),
                is_error_frame=True,
                data=self._payload(rng.randint(0, 8)),
            )
        if kind == "every_dlc":
            length = rng.randint(0, 8)
            return can.Message(
                arbitration_id=known.frame_id,
                is_extended_id=known.is_extended_frame,
                data=self._payload(length),
            )
        if kind == "dlc_mismatch":
            # A DLC field that disagrees with the bytes carried (python-can does not check by default).
            return can.Message(
                arbitration_id=known.frame_id,
                is_extended_id=known.is_extended_frame,
                data=self._payload(rng.randint(0, 8)),
                dlc=rng.randint(0, 15),
            )
        if kind == "fd":
            length = rng.choice(FD_LENGTHS)
            return can.Message(
                arbitration_id=known.frame_id,
                is_extended_id=known.is_extended_frame,
                is_fd=True,
                bitrate_switch=rng.random() < 0.5,
                data=self._payload(length),
            )
        if kind == "random_payload":
            return can.Message(
                arbitration_id=known.frame_id,
                is_extended_id=known.is_extended_frame,
                data=self._payload(known.length),
            )
        if kind == "id_type_swap":
            return can.Message(
                arbitration_id=known.frame_id,
                is_extended_id=not known.is_extended_frame,
                data=self._payload(known.length),
            )
        frame = self._authentic()
        if kind == "bit_flip":
            data = bytearray(frame.data)
            bit = rng.randrange(8 * len(data))
            data[bit // 8] ^= 1 << (bit % 8)
            frame.data = data
        return frame

    def frames(self, count: int) -> Iterator[can.Message]:
        for _ in range(count):
            yield self.frame()


def fuzz(
    total_frames: int, plant: str = "hst", seed: int = 1, per_frame: int = FRAMES_PER_PLANT_FRAME
) -> dict[str, Any]:
    """Run the fuzz; the figures (module docstring)."""
    config = load_config(resolve_config(plant))
    channel = f"hil_plant_fuzz_{seed}_{time.monotonic_ns()}"
    plant_bus = VirtualBus(channel=channel)
    fuzz_bus = VirtualBus(channel=channel)
    clock = SimulatedClock()
    # No receive filter: every fuzzed frame, unknown IDs included, goes through the decode path.
    settings = dataclasses.replace(LoopSettings.from_config(config), rx_filter="all")
    loop = PlantLoop(config, plant_bus, clock, settings=settings)
    fuzzer = FrameFuzzer(loop.settings.signal_map, loop.codec.rx_message_names, seed)
    sent = 0
    non_finite_frames = 0
    began = time.perf_counter()
    try:
        while sent < total_frames:
            batch = min(per_frame, total_frames - sent)
            for message in fuzzer.frames(batch):
                fuzz_bus.send(message)
            sent += batch
            loop.run(max_frames=1)
            if not np.all(np.isfinite(loop.x)):
                non_finite_frames += 1
        # One more frame drains what the last batch left on the bus.
        loop.run(max_frames=1)
        summary = loop.close()
    finally:
        plant_bus.shutdown()
        fuzz_bus.shutdown()
    elapsed = time.perf_counter() - began
    counters = summary["bus"]["codec"]
    problems = summary["problems"]
    return {
        "frames": sent,
        "plant": plant,
        "seed": seed,
        "plant_frames": summary["frames"],
        "kinds": dict(sorted(fuzzer.kinds_made.items())),
        "counters": {k: v for k, v in counters.items() if isinstance(v, int)},
        "loop_rx_frames": summary["bus"]["rx_frames"],
        "rx_errors": summary["bus"]["rx_errors"],
        "counted_once": counters["received"] == sent == summary["bus"]["rx_frames"],
        "internal_errors": problems["internal_errors"],
        "hook_errors": problems["hook_errors"],
        "state": summary["state"],
        "fault_entries": problems["fault_entries"],
        "non_finite_frames": non_finite_frames,
        "finite": non_finite_frames == 0 and bool(np.all(np.isfinite(loop.x))),
        "time_s": round(elapsed, 3),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=100_000)
    parser.add_argument("--plant", default="hst")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    result = fuzz(args.frames, args.plant, args.seed)
    sys.stdout.write(json.dumps(result) + "\n")
    ok = result["counted_once"] and result["finite"] and not result["internal_errors"]
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
