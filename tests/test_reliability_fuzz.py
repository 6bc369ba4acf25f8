"""Fuzzing the plant's receive path (hypothesis): arbitrary frames through the real PlantLoop in
simulated time never make it raise, each lands in exactly one codec counter, and the plant state
stays finite. ``hil-plant bench fuzz`` runs the same check with a million frames, replayably."""

from __future__ import annotations

import itertools

import can
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil_plant.bus.codec import FrameCodec
from hil_plant.config import load_config, resolve_config
from hil_plant.runtime.clock import SimulatedClock
from hil_plant.runtime.loop import PlantLoop

CONFIG = load_config(resolve_config("hst"))
_channels = itertools.count()

# The hst plant's receive IDs (dbc/hil_plant.dbc): valve command, bench control, fault trigger, load.
PLANT_IDS = (0x100, 0x200, 0x201, 0x210)
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


@st.composite
def classic_frames(draw: st.DrawFn) -> can.Message:
    extended = draw(st.booleans())
    frame_id = draw(
        st.one_of(st.sampled_from(PLANT_IDS), st.integers(0, (1 << 29) - 1 if extended else 0x7FF))
    )
    remote = draw(st.booleans())
    data = b"" if remote else draw(st.binary(min_size=0, max_size=8))
    dlc = draw(st.integers(0, 15)) if remote or draw(st.booleans()) else len(data)
    return can.Message(
        arbitration_id=frame_id,
        is_extended_id=extended,
        is_remote_frame=remote,
        is_error_frame=draw(st.integers(0, 9)) == 0,
        dlc=dlc,
        data=data,
    )


@st.composite
def fd_frames(draw: st.DrawFn) -> can.Message:
    length = draw(st.sampled_from(FD_LENGTHS))
    return can.Message(
        arbitration_id=draw(st.sampled_from(PLANT_IDS)),
        is_extended_id=False,
        is_fd=True,
        bitrate_switch=draw(st.booleans()),
        data=draw(st.binary(min_size=length, max_size=length)),
    )


@st.composite
def flipped_commands(draw: st.DrawFn) -> tuple[float, int | None]:
    """An authentic valve command (value, and the bit to flip or None)."""
    current = draw(st.floats(-1000.0, 1000.0))
    bit = draw(st.one_of(st.none(), st.integers(0, 63)))
    return current, bit


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    batches=st.lists(
        st.lists(
            st.one_of(classic_frames(), fd_frames(), flipped_commands()),
            min_size=0,
            max_size=30,
        ),
        min_size=1,
        max_size=8,
    )
)
def test_any_frames_are_counted_once_and_never_break_the_plant(
    batches: list[list[can.Message | tuple[float, int | None]]],
) -> None:
    channel = f"hil_plant_fuzz_test_{next(_channels)}"
    plant_bus = can.Bus(interface="virtual", channel=channel)
    node = can.Bus(interface="virtual", channel=channel)
    try:
        loop = PlantLoop(CONFIG, plant_bus, SimulatedClock())
        sender = FrameCodec(loop.settings.signal_map, tx_messages=("HstValveCmd",), rx_messages=())
        sent = 0
        for batch in batches:
            for item in batch:
                if isinstance(item, tuple):
                    current, bit = item
                    frame = sender.encode_message("HstValveCmd", {"valve_current_mA": current})
                    if bit is not None:
                        data = bytearray(frame.data)
                        data[bit // 8] ^= 1 << (bit % 8)
                        frame.data = data
                else:
                    frame = item
                node.send(frame)
                sent += 1
            loop.run(max_frames=1)
            assert np.all(np.isfinite(loop.x))
        loop.run(max_frames=1)
        summary = loop.close()
    finally:
        plant_bus.shutdown()
        node.shutdown()
    counters = loop.codec.counters
    assert counters.received == sent == summary["bus"]["rx_frames"]
    assert summary["bus"]["rx_errors"] == 0
    assert summary["problems"]["internal_errors"] == 0, summary["problems"]["last_error"]
    assert summary["problems"]["hook_errors"] == {}
    assert summary["state"] != "Fault"
    assert np.all(np.isfinite(loop.x))


def test_bench_fuzz_counts_every_frame_once_in_one_of_four_classes() -> None:
    from hil_plant.bench.fuzz import CLASSES, fuzz

    result = fuzz(4000, seed=7)
    assert result["counted_once"] and result["finite"] and result["internal_errors"] == 0
    assert sum(result["classes"].values()) == 4000 == result["loop_rx_frames"]
    # every mutation of an authentic frame is made, and E2E catches its kind of each
    assert {"bit_flip", "crc_replaced", "counter_skip", "replayed"} <= set(result["kinds"])
    counters = result["counters"]
    assert counters["bad_crc"] > 0 and counters["stale_counter"] > 0 and counters["counter_jump"] > 0
    assert result["classes"]["rejected_e2e"] == sum(counters[f] for f in CLASSES["rejected_e2e"])
    assert result["classes"]["accepted"] > 0 and result["classes"]["ignored"] > 0


def test_a_replayed_frame_is_the_runs_own_and_lands_in_one_counter() -> None:
    from hil_plant.bench.fuzz import FrameFuzzer, _candump, fuzz

    config = load_config(resolve_config("hst"))
    with can.Bus(interface="virtual", channel="fuzz_replay") as bus:
        loop = PlantLoop(config, bus, SimulatedClock())
        fuzzer = FrameFuzzer(loop.settings.signal_map, loop.codec.rx_message_names, 5)
        frames = [_candump(m) for m in fuzzer.frames(400)]
        again = FrameFuzzer(loop.settings.signal_map, loop.codec.rx_message_names, 5)
        assert [_candump(m) for m in again.frames(120)] == frames[:120]  # whatever the count
        loop.close()
    for index in (0, 49, 50, 377):
        replayed = fuzz(1, seed=5, replay=index)["replayed"]
        assert replayed["frame"] == frames[index]
        assert len(replayed["counted_as"]) == 1
