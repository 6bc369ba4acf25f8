"""Encode/decode timing of the codec per frame, next to cantools' own encode/decode.

``python -m hil_plant.bench.codec [--frames N]`` prints one JSON object on the last line. Timing on
shared machines is noisy: read the codec's figures against the cantools figures of the same run
rather than as absolutes. The ``hil-plant bench`` command may call ``codec_timing()``.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from hil_plant.bus.codec import ControllerCodec, PlantCodec
from hil_plant.bus.dbc import Dbc
from hil_plant.bus.plant_maps import default_signal_map, rig_dbc
from hil_plant.rigs import get_rig, rig_names


def _best_us_per_call(function: Callable[[], object], calls: int, repeats: int = 5) -> float:
    """Best of ``repeats`` runs, in microseconds per call (the minimum is the least disturbed)."""
    best_s = float("inf")
    for _ in range(repeats):
        start_ns = time.perf_counter_ns()
        for _ in range(calls):
            function()
        best_s = min(best_s, (time.perf_counter_ns() - start_ns) * 1e-9)
    return best_s / calls * 1e6


def codec_timing(frames: int = 20_000, plant: str = "hst", dbc: Dbc | None = None) -> dict[str, Any]:
    """Microseconds per frame: encode a reading frame, decode a command frame, and cantools'."""
    dbc = dbc if dbc is not None else rig_dbc(plant)
    signal_map = default_signal_map(plant, dbc)
    plant_codec = PlantCodec(signal_map)
    controller_codec = ControllerCodec(signal_map)
    fast_message = plant_codec.tx_message_names[0]
    command_message = controller_codec.tx_message_names[0]
    readings = {name: 1.0 for name in plant_codec.reading_names}
    readings_array = np.ones(len(plant_codec.reading_names))
    commands = {name: 1.0 for name in controller_codec.command_names}
    command_frames = [controller_codec.encode_message(command_message, commands) for _ in range(frames + 1)]
    # Consecutive counters: every decode below is accepted, the path the loop takes.
    frame_iter = iter(command_frames)

    def decode_next() -> object:
        return plant_codec.decode(next(frame_iter))

    cantools_message = dbc.message(fast_message)
    raw = {s.name: 0 for s in cantools_message.signals}
    payload = cantools_message.encode(raw, scaling=False, strict=False)
    result = {
        "plant": plant,
        "frames": frames,
        "encode_reading_dict_us": _best_us_per_call(
            lambda: plant_codec.encode_message(fast_message, readings), frames
        ),
        "encode_reading_array_us": _best_us_per_call(
            lambda: plant_codec.encode_message(fast_message, readings_array), frames
        ),
        "decode_command_us": _best_us_per_call(decode_next, frames, repeats=1),
        "cantools_encode_us": _best_us_per_call(lambda: cantools_message.encode(raw), frames),
        "cantools_decode_us": _best_us_per_call(lambda: cantools_message.decode(payload), frames),
        "empty_call_us": _best_us_per_call(lambda: None, frames),
        "decode_accepted": plant_codec.counters.accepted,
    }
    return result


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else "")
    parser.add_argument("--frames", type=int, default=20_000)
    parser.add_argument(
        "--plant", default="hst", choices=[name for name in rig_names() if get_rig(name).signal_map]
    )
    args = parser.parse_args(argv)
    print(json.dumps(codec_timing(args.frames, args.plant)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
