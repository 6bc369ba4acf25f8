"""Bad frames on the bus: each kind is counted by the plant's codec and changes nothing else; random
frames never make the loop raise and the plant stays finite (hypothesis)."""

from __future__ import annotations

import dataclasses
import math
import struct
from collections.abc import Callable
from functools import cache

import can
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil_plant.bus.e2e import e2e_crc
from hil_plant.config import load_config, resolve_config
from hil_plant.models.base import FloatArray
from hil_plant.runtime.hooks import FrameHooks
from hil_plant.runtime.rig import VirtualRig
from hil_plant.runtime.settings import LoopSettings
from hil_plant.solver.simulate import steady_state

# Frame IDs and E2E data IDs of dbc/hil_plant.dbc that the hst plant receives.
HST_VALVE_CMD = 0x100
HST_LOAD_SETPOINT = 0x210
PLANT_CONTROL = 0x200
FAULT_TRIGGER = 0x201
DATA_IDS = {0x100: 4352, 0x101: 4353, 0x200: 4608, 0x201: 4609, 0x210: 4624, 0x211: 4625, 0x280: 4736}
INJECT_AT_S = 0.1
HST_CONFIG = load_config(resolve_config("hst"))


@cache
def hst_initial_state() -> FloatArray:
    config = load_config(resolve_config("hst"))
    return steady_state(config.model, config.params, config.model.input_vector(config.initial_inputs))


def protected(frame_id: int, payload: bytearray) -> can.Message:
    """``payload`` with its E2E CRC in byte 0, as an authentic sender would send it."""
    payload[0] = e2e_crc(payload, 0, DATA_IDS[frame_id])
    return can.Message(arbitration_id=frame_id, is_extended_id=False, data=bytes(payload))


def valve_command(counter: int, current_mA: float) -> bytearray:
    payload = bytearray(8)
    payload[1] = counter & 0x0F
    payload[2:4] = round(current_mA / 0.001).to_bytes(2, "little", signed=True)
    return payload


class ReadingsTrace(FrameHooks):
    def __init__(self) -> None:
        self.rows: list[tuple[float, ...]] = []

    def on_readings(self, t_s: float, readings: dict[str, float]) -> dict[str, float]:
        self.rows.append(tuple(float(v) for v in readings.values()))
        return readings


class Sniffer:
    """A listener on the rig's channel that remembers the controller's last valve command."""

    def __init__(self, rig: VirtualRig) -> None:
        self.bus = can.Bus(interface="virtual", channel=rig.channel)
        self.last_command: can.Message | None = None

    def poll(self) -> None:
        while (frame := self.bus.recv(timeout=0.0)) is not None:
            if frame.arbitration_id == HST_VALVE_CMD:
                self.last_command = frame


Injector = Callable[[Sniffer], can.Message]


def short_dlc(sniffer: Sniffer) -> can.Message:
    return can.Message(
        arbitration_id=HST_VALVE_CMD, is_extended_id=False, data=bytes(valve_command(1, 10.0)[:4])
    )


def bad_checksum(sniffer: Sniffer) -> can.Message:
    frame = protected(HST_VALVE_CMD, valve_command(3, 10.0))
    frame.data[0] ^= 0x5A
    return frame


def stale_counter(sniffer: Sniffer) -> can.Message:
    # The controller's last counter again, with another value and a correct CRC: a replay.
    assert sniffer.last_command is not None
    counter = sniffer.last_command.data[1] & 0x0F
    return protected(HST_VALVE_CMD, valve_command(counter, 10.0))


def unknown_id(sniffer: Sniffer) -> can.Message:
    return can.Message(arbitration_id=0x7AB, is_extended_id=False, data=bytes(range(8)))


def out_of_range(sniffer: Sniffer) -> can.Message:
    # LoadResistance is an IEEE float with range 1e9..1e12 N s/m^5: 5e12 is outside it.
    payload = bytearray(8)
    payload[4:8] = struct.pack("<f", 5.0e12)
    return protected(HST_LOAD_SETPOINT, payload)


def run_rig(
    injector: Injector | None, rx_filter: str = "all"
) -> tuple[list[tuple[float, ...]], dict[str, int], FloatArray]:
    """The rig with one bad frame injected; ``rx_filter: all`` (every frame reaches the codec) unless
    told otherwise. The counts: the codec's, and the receive filter's ``filtered_frames``."""
    trace = ReadingsTrace()
    settings = dataclasses.replace(LoopSettings.from_config(HST_CONFIG), rx_filter=rx_filter)
    with VirtualRig(HST_CONFIG, hooks=trace, settings=settings, initial_state=hst_initial_state()) as rig:
        sniffer = Sniffer(rig)
        injected = False

        def inject(t_s: float) -> None:
            nonlocal injected
            sniffer.poll()
            if injector is not None and not injected and t_s >= INJECT_AT_S - 1e-9:
                rig.bench_bus.send(injector(sniffer))
                injected = True

        # After the controller (whose frame the sniffer must see), before the bench peer.
        rig.loop.peers.insert(1, inject)
        try:
            rig.run(0.3)
        finally:
            sniffer.bus.shutdown()
        bus = rig.summary()["bus"]
        state = rig.loop.x.copy()
    counts = {key: value for key, value in bus["codec"].items() if isinstance(value, int)}
    counts["filtered_frames"] = bus["rx_filter"]["filtered_frames"]
    return trace.rows, counts, state


@cache
def baseline(rx_filter: str = "all") -> tuple[list[tuple[float, ...]], dict[str, int], FloatArray]:
    return run_rig(None, rx_filter)


@pytest.mark.parametrize(
    ("injector", "counter"),
    [
        (short_dlc, "wrong_length"),
        (bad_checksum, "bad_crc"),
        (stale_counter, "stale_counter"),
        (unknown_id, "unknown_id"),
        (out_of_range, "out_of_range"),
    ],
    ids=["short_dlc", "bad_checksum", "stale_counter", "unknown_id", "out_of_range"],
)
def test_bad_frame_is_counted_and_changes_nothing_else(injector: Injector, counter: str) -> None:
    rows, counts, state = run_rig(injector)
    base_rows, base_counts, base_state = baseline()
    assert counts[counter] == base_counts[counter] + 1
    assert counts["received"] == base_counts["received"] + 1
    assert counts["accepted"] == base_counts["accepted"]
    for key, value in counts.items():
        if key not in (counter, "received", "rejected"):
            assert value == base_counts[key], key
    # Not one reading of not one frame differs from the run without the bad frame.
    assert rows == base_rows
    np.testing.assert_array_equal(state, base_state)


def test_unknown_id_is_filtered_and_counted_by_default() -> None:
    """With the default receive filter the frame on an unknown ID never reaches the codec: the bus
    counts it as filtered, and nothing else changes."""
    rows, counts, state = run_rig(unknown_id, rx_filter="plant_ids")
    base_rows, base_counts, base_state = baseline("plant_ids")
    assert counts["filtered_frames"] == base_counts["filtered_frames"] + 1
    assert {k: v for k, v in counts.items() if k != "filtered_frames"} == {
        k: v for k, v in base_counts.items() if k != "filtered_frames"
    }
    assert counts["unknown_id"] == 0
    assert rows == base_rows
    np.testing.assert_array_equal(state, base_state)


# ---------------------------------------------------------------------------------------------
# Random frames: arbitrary bytes, and authentic-looking ones (correct CRC, any counter and value).

arbitrary_frames = st.builds(
    lambda frame_id, extended, data, remote, error, fd: can.Message(
        arbitration_id=frame_id,
        is_extended_id=extended,
        data=data,
        dlc=len(data),
        is_remote_frame=remote,
        is_error_frame=error,
        is_fd=fd,
    ),
    frame_id=st.one_of(st.sampled_from(sorted(DATA_IDS)), st.integers(0, 0x7FF)),
    extended=st.booleans(),
    data=st.binary(min_size=0, max_size=8),
    remote=st.booleans(),
    error=st.booleans(),
    fd=st.booleans(),
)

authentic_frames = st.builds(
    lambda frame_id, payload: protected(frame_id, bytearray(payload)),
    frame_id=st.sampled_from([HST_VALVE_CMD, HST_LOAD_SETPOINT, PLANT_CONTROL, FAULT_TRIGGER]),
    payload=st.binary(min_size=8, max_size=8),
)


class FrameStorm:
    """Puts the drawn frames on the bus, a few per plant frame."""

    def __init__(self, rig: VirtualRig, frames: list[can.Message]) -> None:
        self.rig = rig
        self.frames = list(frames)

    def __call__(self, t_s: float) -> None:
        for _ in range(3):
            if self.frames:
                self.rig.bench_bus.send(self.frames.pop(0))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(frames=st.lists(st.one_of(arbitrary_frames, authentic_frames), min_size=1, max_size=60))
def test_random_frames_never_make_the_loop_raise_and_the_plant_stays_finite(
    frames: list[can.Message],
) -> None:
    # rx_filter all: every drawn frame goes through the decode path.
    settings = dataclasses.replace(LoopSettings.from_config(HST_CONFIG), rx_filter="all")
    with VirtualRig(HST_CONFIG, settings=settings, initial_state=hst_initial_state()) as rig:
        rig.loop.peers.insert(1, FrameStorm(rig, frames))
        rig.run(0.05)
        summary = rig.summary()
        assert np.all(np.isfinite(rig.loop.x))
    problems = summary["problems"]
    assert problems["internal_errors"] == 0, problems["last_error"]
    assert problems["hook_errors"] == {}
    assert problems["peer_errors"] == 0
    codec = summary["bus"]["codec"]
    assert sum(codec["non_finite"].values()) == 0
    assert all(value is not None and math.isfinite(value) for value in summary["final"]["readings"].values())
    # Every frame the plant drained went through the codec exactly once.
    assert codec["received"] == summary["bus"]["rx_frames"]
