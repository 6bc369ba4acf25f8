"""Fuzzing the plant's receive path (hypothesis): arbitrary frames through the real PlantLoop in
simulated time never make it raise, each lands in exactly one codec counter, and the plant state
stays finite. ``tools/fuzz_rx.py`` runs the same check with 100,000 frames."""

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
