"""Flooding in simulated time: valve commands at 10x their cycle rate plus a babbling node at the
bus's frame limit (about 3.7 frames per 1 ms frame at 500 kbit/s). The plant applies the newest
valid command of each burst, counts every frame (the babble as unknown IDs), never raises, and
the flood shows in the summary (received frames per plant frame, the command's rate against its
cycle rate). On hil_plant's virtual bus the default receive filter keeps the babble away from the
codec and counts it as filtered; on python-can's own virtual bus (no filter: its software filter
would end a drain early) the codec counts it as unknown IDs. The timing side (deadline statistics
within 1.5x of an unloaded run) is ``tools/flood_bench.py``, on the wall clock."""

from __future__ import annotations

import itertools
import random

import can
import pytest

from hil_plant.bus.codec import FrameCodec
from hil_plant.bus.virtual import VirtualBus
from hil_plant.config import load_config, resolve_config
from hil_plant.runtime.clock import SimulatedClock
from hil_plant.runtime.hooks import FrameHooks
from hil_plant.runtime.loop import PlantLoop

CONFIG = load_config(resolve_config("hst"))
COMMANDS_PER_FRAME = 10  # HstValveCmd cycles every 1 ms, the plant's frame
BABBLE_PER_FRAME = 3.7
_channels = itertools.count()


class Applied(FrameHooks):
    """The valve command each frame's step applies and the size of each RX drain."""

    def __init__(self) -> None:
        self.applied: list[float] = []
        self.bursts: list[int] = []

    def on_rx_frames(self, t_s: float, frames: list[can.Message]) -> list[can.Message]:
        self.bursts.append(len(frames))
        return frames

    def on_commands(self, t_s: float, commands: dict[str, float]) -> dict[str, float]:
        self.applied.append(commands["valve_current_mA"])
        return commands


@pytest.mark.parametrize("filtered", [True, False], ids=["hil_plant_virtual", "python_can_virtual"])
def test_flood_applies_the_newest_command_and_shows_in_the_summary(filtered: bool) -> None:
    channel = f"hil_plant_flood_test_{next(_channels)}"
    if filtered:
        plant_bus: can.BusABC = VirtualBus(channel=channel)
    else:
        plant_bus = can.Bus(interface="virtual", channel=channel)
    node = can.Bus(interface="virtual", channel=channel)
    hooks = Applied()
    rng = random.Random(7)
    try:
        loop = PlantLoop(CONFIG, plant_bus, SimulatedClock(), hooks=hooks)
        codec = FrameCodec(loop.settings.signal_map, tx_messages=("HstValveCmd",), rx_messages=())
        newest: list[float] = []
        babble_due = 0.0
        frames = 500
        for _ in range(frames):
            values = [round(rng.uniform(-10.0, 10.0), 3) for _ in range(COMMANDS_PER_FRAME)]
            for value in values:
                node.send(codec.encode_message("HstValveCmd", {"valve_current_mA": value}))
            newest.append(values[-1])
            babble_due += BABBLE_PER_FRAME
            while babble_due >= 1.0:
                babble_due -= 1.0
                node.send(can.Message(arbitration_id=rng.randrange(0x600, 0x700), data=rng.randbytes(8)))
            # A burst of damaged commands after the good ones must not displace the newest valid one.
            bad = codec.encode_message("HstValveCmd", {"valve_current_mA": 99.0})
            bad.data = bytearray(bad.data)
            bad.data[0] ^= 0xFF
            node.send(bad)
            loop.run(max_frames=1)
            while node.recv(timeout=0.0) is not None:
                pass
        summary = loop.close()
    finally:
        plant_bus.shutdown()
        node.shutdown()
    # Frame k decodes what was sent before it: the newest valid command of burst k.
    assert hooks.applied == pytest.approx(newest, abs=1e-6)  # raw steps of 0.001 mA
    bus = summary["bus"]
    codec_counts = bus["codec"]
    commands = frames * (COMMANDS_PER_FRAME + 1)
    babble = int(frames * BABBLE_PER_FRAME + 1e-9)
    rx_filter = bus["rx_filter"]
    if filtered:
        assert rx_filter["applied_in"] == "virtual"
        assert rx_filter["filtered_frames"] == babble
        assert bus["rx_frames"] == codec_counts["received"] == commands
        assert codec_counts["unknown_id"] == 0
        assert max(hooks.bursts) == COMMANDS_PER_FRAME + 1
    else:
        assert rx_filter["applied_in"] is None and rx_filter["filtered_frames"] is None
        assert bus["rx_frames"] == codec_counts["received"] == commands + babble
        assert codec_counts["unknown_id"] == babble
        assert max(hooks.bursts) >= COMMANDS_PER_FRAME + 1 + 3
    assert codec_counts["accepted"] == frames * COMMANDS_PER_FRAME
    assert codec_counts["bad_crc"] == frames
    # The flood in the summary: received frames per plant frame, far above the one command a cycle,
    # and the valve command accepted at 10x its cycle rate.
    assert bus["rx_frames"] / summary["frames"] > COMMANDS_PER_FRAME
    rate = bus["rx_rate"]
    assert rate["messages"]["HstValveCmd"]["x_cycle"] == pytest.approx(COMMANDS_PER_FRAME)
    assert rate["over_rate"] == ["HstValveCmd"]
    assert summary["problems"]["internal_errors"] == 0
    assert summary["problems"]["hook_errors"] == {}
    assert summary["state"] == "Running"
