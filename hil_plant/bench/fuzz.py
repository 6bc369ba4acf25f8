"""``hil-plant bench fuzz``: generated frames through the plant's real receive path (decode, E2E,
the state machine, the step), in simulated time.

Frames of every shape a CAN bus (or a broken node) can produce go onto the loop's virtual bus from
a second node, a batch of ``FRAMES_PER_PLANT_FRAME`` before every plant frame: random standard and
extended IDs, remote and error frames, every DLC on the plant's own IDs (and DLCs that disagree
with the data length), CAN FD frames up to 64 bytes, random payloads on the plant's IDs, authentic
frames (alive counter and CRC right), and mutations of authentic frames: one bit flipped, the CRC
byte replaced, a counter that skips ahead, the last authentic frame sent again (a replay). The
loop decodes and supervises them as on a bench. At the end every frame must be counted exactly once
as accepted, rejected by E2E (CRC, stale or jumping counter), rejected as a malformed or foreign
frame (length, id type, remote, error, FD, out of range, undecodable) or ignored (an id the plant
does not receive), and in the loop's rx_frames; nothing may have been raised inside the loop, and
the plant state must be finite after every frame.

Frame ``k`` of a seed is drawn from a generator seeded with the seed and ``k``, so the same seed
gives the same frames whatever the count, and ``--replay K`` rebuilds the run up to frame ``K``
(each frame's history, the authentic sender's counters and the plant's state, is the run's own),
prints frame ``K`` in candump ``-L`` form with the counter it landed in, and nothing else runs.

    hil-plant bench fuzz --frames 1000000 [--plant hst|cylinder] [--seed 1]
    hil-plant bench fuzz --seed 1 --replay 123456

The last line on stdout is JSON: frames, the four classes and per-counter totals, time, finite.
"""

from __future__ import annotations

import argparse
import dataclasses
import random
import sys
import time
from collections.abc import Iterator
from typing import Any

import can
import numpy as np

from hil_plant.bus.codec import CodecCounters, FrameCodec
from hil_plant.bus.signal_map import SignalMap
from hil_plant.bus.virtual import VirtualBus
from hil_plant.config import load_config, resolve_config
from hil_plant.errors import ConfigError
from hil_plant.runtime.clock import SimulatedClock
from hil_plant.runtime.loop import PlantLoop
from hil_plant.runtime.settings import LoopSettings

#: Frames put on the bus before each plant frame: a heavy, bursty load on the drain.
FRAMES_PER_PLANT_FRAME = 50
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
KINDS = (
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
    "crc_replaced",
    "counter_skip",
    "replayed",
)
#: How the codec's counters (``CodecCounters.RX_FIELDS``) fall into the four classes of a frame.
CLASSES: dict[str, tuple[str, ...]] = {
    "accepted": ("accepted",),
    "rejected_e2e": ("bad_crc", "stale_counter", "counter_jump"),
    "rejected_frame": (
        "wrong_length",
        "id_type_mismatch",
        "remote_frame",
        "error_frame",
        "fd_frame",
        "out_of_range",
        "undecodable",
    ),
    "ignored": ("unknown_id",),
}


class FrameFuzzer:
    """Random frames aimed at the plant's receive path (module docstring)."""

    def __init__(self, signal_map: SignalMap, rx_messages: tuple[str, ...], seed: int) -> None:
        self.seed = seed
        self.random = random.Random(seed)
        self.index = 0  # the next frame's index
        self._last_authentic: can.Message | None = None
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
        """The next frame: drawn from a generator seeded with the seed and its index."""
        # a tuple cannot seed random.Random: the index goes into the high bits of one integer
        self.random.seed((self.index << 32) | (self.seed & 0xFFFFFFFF))
        self.index += 1
        rng = self.random
        kind = rng.choice(KINDS)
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
        if kind == "replayed" and self._last_authentic is not None:
            last = self._last_authentic
            return can.Message(
                arbitration_id=last.arbitration_id, is_extended_id=last.is_extended_id, data=bytes(last.data)
            )
        if kind == "counter_skip":
            for _ in range(rng.randint(1, 14)):  # frames the bus never carried
                self._authentic()
        frame = self._authentic()
        self._last_authentic = frame
        if kind == "bit_flip":
            data = bytearray(frame.data)
            bit = rng.randrange(8 * len(data))
            data[bit // 8] ^= 1 << (bit % 8)
            frame.data = data
        elif kind == "crc_replaced":
            data = bytearray(frame.data)
            data[-1] = (data[-1] + rng.randint(1, 255)) & 0xFF  # the profile's CRC: the last byte
            frame.data = data
        return frame

    def frames(self, count: int) -> Iterator[can.Message]:
        for _ in range(count):
            yield self.frame()


def fuzz(
    total_frames: int,
    plant: str = "hst",
    seed: int = 1,
    per_frame: int = FRAMES_PER_PLANT_FRAME,
    replay: int | None = None,
) -> dict[str, Any]:
    """Run the fuzz; the figures (module docstring). With ``replay``, the run up to that frame
    and what became of it."""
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
    replayed: dict[str, Any] | None = None
    if replay is not None:
        total_frames = replay + 1
    began = time.perf_counter()
    try:
        while sent < total_frames:
            batch = min(per_frame, total_frames - sent)
            messages = list(fuzzer.frames(batch))
            if replay is not None and sent + batch > replay:
                # the replayed frame alone in the last plant frame, what came before it as in the run
                for message in messages[:-1]:
                    fuzz_bus.send(message)
                if batch > 1:
                    loop.run(max_frames=1)
                before = loop.codec.counters.as_dict()
                fuzz_bus.send(messages[-1])
                loop.run(max_frames=1)
                after = loop.codec.counters.as_dict()
                landed = [name for name in CodecCounters.RX_FIELDS if after[name] != before[name]]
                replayed = {"index": replay, "frame": _candump(messages[-1]), "counted_as": landed}
                sent += batch
                break
            for message in messages:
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
    classes = {name: sum(counters[field] for field in fields) for name, fields in CLASSES.items()}
    return {
        "frames": sent,
        "plant": plant,
        "seed": seed,
        **({"replayed": replayed} if replayed is not None else {}),
        "plant_frames": summary["frames"],
        "kinds": dict(sorted(fuzzer.kinds_made.items())),
        "classes": classes,
        "counters": {k: v for k, v in counters.items() if isinstance(v, int)},
        "loop_rx_frames": summary["bus"]["rx_frames"],
        "rx_errors": summary["bus"]["rx_errors"],
        "counted_once": sum(classes.values()) == counters["received"] == sent == summary["bus"]["rx_frames"],
        "internal_errors": problems["internal_errors"],
        "hook_errors": problems["hook_errors"],
        "state": summary["state"],
        "fault_entries": problems["fault_entries"],
        "non_finite_frames": non_finite_frames,
        "finite": non_finite_frames == 0 and bool(np.all(np.isfinite(loop.x))),
        "time_s": round(elapsed, 3),
        "frames_per_s": round(sent / elapsed) if elapsed > 0 else None,
    }


def _candump(message: can.Message) -> str:
    """A frame as a candump ``-L`` line's frame part (``123#DEAD``, ``1FFFFFFF#R``, FD ``##``)."""
    width = 8 if message.is_extended_id else 3
    frame_id = f"{message.arbitration_id:0{width}X}"
    if message.is_remote_frame:
        return f"{frame_id}#R{message.dlc:X}"
    if message.is_fd:
        return f"{frame_id}##{int(message.bitrate_switch)}{bytes(message.data).hex().upper()}"
    return f"{frame_id}#{bytes(message.data).hex().upper()}" + (
        " (error frame)" if message.is_error_frame else ""
    )


def run_fuzz_bench(args: argparse.Namespace) -> dict[str, Any]:
    """``hil-plant bench fuzz`` (module docstring): a line a person reads, the figures as JSON."""
    frames = int(args.frames)
    if frames < 1:
        raise ConfigError("--frames", f"must be at least 1, got {frames}")
    replay = args.replay
    if replay is not None and replay < 0:
        raise ConfigError("--replay", f"must be a frame index of 0 or more, got {replay}")
    result = fuzz(frames, args.plant, int(args.seed), replay=replay)
    if replay is not None:
        said = result["replayed"]
        sys.stdout.write(
            f"frame {said['index']} of seed {args.seed}: {said['frame']} -> {', '.join(said['counted_as'])}\n"
        )
    else:
        classes = result["classes"]
        sys.stdout.write(
            f"fuzz: {result['frames']} frames in {result['time_s']:.1f} s "
            f"({result['frames_per_s']} a second): "
            f"accepted {classes['accepted']}, rejected by E2E {classes['rejected_e2e']}, rejected as "
            f"malformed {classes['rejected_frame']}, ignored {classes['ignored']}; counted once "
            f"{result['counted_once']}, internal errors {result['internal_errors']}, "
            f"finite {result['finite']}\n"
        )
    return result
