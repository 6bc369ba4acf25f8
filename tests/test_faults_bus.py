"""Bus faults change exactly the frames of their message, and the plant's codec sees what each one
should cause (bad CRC, stale or jumping counter, wrong length, lost or late frames); in the loop a
silent command drives the plant to its safe state and the frame log keeps what was on the bus."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import can
import pytest
from test_faults_support import HandFrame, decode_signals, drive, injector, plant_config, run_loop

from hil_plant.bus.codec import ControllerCodec, FrameCodec, PlantCodec
from hil_plant.bus.dbc import load_dbc
from hil_plant.bus.e2e import e2e_crc
from hil_plant.runtime.recorder import FRAMES_LOG, RunRecorder
from hil_plant.runtime.settings import LoopSettings

VALVE_CMD = 0x100
LOAD_SETPOINT = 0x210
FEEDBACK_FAST = 0x180
WINDOW = {"at_s": 0.02, "duration_s": 0.02}  # frames 20..39
N = 60


def signal_map() -> Any:
    return LoopSettings.from_config(plant_config()).signal_map


def command_frames(count: int = N) -> list[can.Message]:
    """The controller's valve command, one frame per loop frame, counters 0, 1, 2, ..."""
    codec = ControllerCodec(signal_map())
    return [codec.encode_message("HstValveCmd", {"valve_current_mA": 0.01 * k}) for k in range(count)]


def load_frames(count: int = N) -> list[can.Message]:
    """A second message on the same RX stream (the bench's load setpoint): it must come through
    every fault on the valve command untouched."""
    sender = FrameCodec(signal_map(), tx_messages=["HstLoadSetpoint"], rx_messages=[])
    return [sender.encode_message("HstLoadSetpoint", {"load_resistance_Nsm5": 5.0e9}) for _ in range(count)]


def run_rx(
    entry: dict[str, Any], seed: int = 0, frames: int = N
) -> tuple[list[HandFrame], list[can.Message], list[can.Message]]:
    commands, loads = command_frames(frames), load_frames(frames)
    result = drive(injector(entry, seed=seed), frames, rx=lambda k: [commands[k], loads[k]])
    return result, commands, loads


def of_id(result: list[HandFrame], frame_id: int, direction: str = "rx") -> list[list[can.Message]]:
    return [[m for m in getattr(frame, direction) if m.arbitration_id == frame_id] for frame in result]


def decode_counts(result: list[HandFrame]) -> Counter[str]:
    codec = PlantCodec(signal_map())
    for frame in result:
        codec.decode_all(frame.rx)
    counters = codec.counters.as_dict()
    return Counter({key: value for key, value in counters.items() if isinstance(value, int) and value})


def assert_load_frames_untouched(result: list[HandFrame], loads: list[can.Message]) -> None:
    assert [frames for frames in of_id(result, LOAD_SETPOINT)] == [[frame] for frame in loads]


def test_drop_with_probability_one_loses_every_frame_in_the_window() -> None:
    result, commands, loads = run_rx({"kind": "drop", "target": "HstValveCmd", **WINDOW})
    seen = of_id(result, VALVE_CMD)
    assert all(seen[k] == [] for k in range(20, 40))
    assert all(seen[k] == [commands[k]] for k in [*range(20), *range(40, N)])
    assert_load_frames_untouched(result, loads)


def test_random_drops_follow_the_probability_and_the_seed() -> None:
    entry = {"kind": "drop", "target": "HstValveCmd", "probability": 0.3, "at_s": 0.0}
    result, _, _ = run_rx(entry, seed=1, frames=2000)
    kept = [len(frames) for frames in of_id(result, VALVE_CMD)]
    assert 0.25 < 1 - sum(kept) / 2000 < 0.35
    again, _, _ = run_rx(entry, seed=1, frames=2000)
    assert kept == [len(frames) for frames in of_id(again, VALVE_CMD)]


def test_burst_drops_lose_frames_in_runs() -> None:
    result, _, _ = run_rx(
        {"kind": "drop", "target": "HstValveCmd", "probability": 0.1, "burst_frames": 4, "at_s": 0.0},
        frames=2000,
    )
    kept = "".join("1" if frames else "0" for frames in of_id(result, VALVE_CMD))
    runs = [len(run) for run in kept.split("1") if run]
    assert runs and all(length % 4 == 0 for length in runs[:-1])


def test_silent_loses_every_frame_and_the_codec_counts_nothing_for_it() -> None:
    result, _, loads = run_rx({"kind": "silent", "target": "HstValveCmd", **WINDOW})
    assert sum(len(frames) for frames in of_id(result, VALVE_CMD)) == N - 20
    assert_load_frames_untouched(result, loads)
    # The next frame after the gap skips 20 counters: the receiver rejects it and re-syncs.
    assert decode_counts(result)["counter_jump"] == 1


def test_delay_passes_each_frame_on_n_frames_late_and_releases_the_rest_at_the_end() -> None:
    result, commands, loads = run_rx({"kind": "delay", "target": "HstValveCmd", "frames": 5, **WINDOW})
    seen = of_id(result, VALVE_CMD)
    for k in range(25, 40):
        assert seen[k] == [commands[k - 5]]
    assert all(seen[k] == [] for k in range(20, 25))
    # The frames still held when the fault ends come first in the next frame, in order.
    assert seen[40] == [*commands[35:40], commands[40]]
    assert sum(len(frames) for frames in seen) == N  # nothing lost
    assert_load_frames_untouched(result, loads)


def test_reorder_swaps_consecutive_frames() -> None:
    result, commands, _ = run_rx({"kind": "reorder", "target": "HstValveCmd", **WINDOW})
    delivered = [frame for frames in of_id(result, VALVE_CMD) for frame in frames]
    order = [commands.index(frame) for frame in delivered]
    assert order[:20] == list(range(20))
    assert order[20:40] == [21, 20, 23, 22, 25, 24, 27, 26, 29, 28, 31, 30, 33, 32, 35, 34, 37, 36, 39, 38]
    assert order[40:] == list(range(40, N))


def test_corrupt_flips_bits_and_the_crc_check_catches_every_frame() -> None:
    result, commands, loads = run_rx({"kind": "corrupt", "target": "HstValveCmd", "bits": 2, **WINDOW})
    for k in range(20, 40):
        (faulted,) = of_id(result, VALVE_CMD)[k]
        flipped = sum(bin(a ^ b).count("1") for a, b in zip(faulted.data, commands[k].data, strict=True))
        assert flipped == 2
        assert commands[k].data != faulted.data  # the original frame object is left as it came
    counts = decode_counts(result)
    assert counts["bad_crc"] == 20
    assert_load_frames_untouched(result, loads)


def test_counter_freeze_keeps_the_crc_valid_so_the_frames_are_stale() -> None:
    result, _, _ = run_rx({"kind": "counter_freeze", "target": "HstValveCmd", **WINDOW})
    counts = decode_counts(result)
    assert counts["stale_counter"] == 19  # the first frame of the window passes, the rest repeat it
    assert counts["bad_crc"] == 0
    assert counts["counter_jump"] == 1  # the sender's own counter is 20 ahead when the fault ends


def test_counter_jump_shifts_the_counter_with_a_valid_crc() -> None:
    result, commands, _ = run_rx({"kind": "counter_jump", "target": "HstValveCmd", "step": 5, **WINDOW})
    for k in range(20, 40):
        (faulted,) = of_id(result, VALVE_CMD)[k]
        assert faulted.data[1] & 0x0F == (commands[k].data[1] + 5) & 0x0F
    counts = decode_counts(result)
    assert counts["counter_jump"] == 2  # into the shifted sequence and back out of it
    assert counts["bad_crc"] == 0 and counts["accepted"] == 2 * N - 2


def test_wrong_checksum_is_rejected_by_the_crc_check() -> None:
    result, commands, _ = run_rx({"kind": "wrong_checksum", "target": "HstValveCmd", "crc_xor": 1, **WINDOW})
    (faulted,) = of_id(result, VALVE_CMD)[25]
    assert faulted.data[0] == commands[25].data[0] ^ 1 and faulted.data[1:] == commands[25].data[1:]
    assert decode_counts(result)["bad_crc"] == 20


def test_changed_dlc_is_rejected_as_wrong_length() -> None:
    result, _, _ = run_rx({"kind": "dlc", "target": "HstValveCmd", "dlc": 6, **WINDOW})
    (faulted,) = of_id(result, VALVE_CMD)[25]
    assert faulted.dlc == 6 and len(faulted.data) == 6
    assert decode_counts(result)["wrong_length"] == 20


def test_babble_injects_frames_at_its_rate() -> None:
    result, commands, loads = run_rx({"kind": "babble", "target": "HstValveCmd", "rate_hz": 2500, **WINDOW})
    seen = of_id(result, VALVE_CMD)
    extra = [len(frames) - 1 for frames in seen]
    # due on the grid start + n / 2500 up to each frame's time: 48 by the last active frame
    assert sum(extra) == 48 and extra[20] == 1 and all(count in (2, 3) for count in extra[21:40])
    assert all(extra[k] == 0 for k in [*range(20), *range(40, N)])
    assert all(frames[0] is commands[k] for k, frames in enumerate(seen))  # the real frame first
    assert decode_counts(result)["bad_crc"] == 48  # zeros: the E2E check rejects them
    assert_load_frames_untouched(result, loads)


def test_babble_with_values_is_a_second_sender_with_a_valid_crc() -> None:
    entry = {
        "kind": "babble",
        "target": "0x100",
        "rate_hz": 1000,
        "values": {"valve_current_mA": 0.0},
        **WINDOW,
    }
    result, _, _ = run_rx(entry)
    babbled = [frames[1] for frames in of_id(result, VALVE_CMD)[20:40]]
    message = load_dbc().message("HstValveCmd")
    for counter, frame in enumerate(babbled):
        assert frame.data[0] == e2e_crc(frame.data, 0, 4352)
        assert frame.data[1] & 0x0F == counter % 16
        assert decode_signals(message.frame_id, frame.data)["ValveCurrent"] == 0.0
    counts = decode_counts(result)
    assert counts["bad_crc"] == 0 and counts["stale_counter"] + counts["counter_jump"] > 10


def test_babble_on_a_bare_frame_id_the_dbc_does_not_know() -> None:
    result, _, _ = run_rx({"kind": "babble", "target": "0x005", "rate_hz": 1000, "data": "de ad", **WINDOW})
    extra = [m for frame in result for m in frame.rx if m.arbitration_id == 0x005]
    assert len(extra) == 20 and all(bytes(m.data) == b"\xde\xad" for m in extra)
    assert decode_counts(result)["unknown_id"] == 20


def test_a_fault_on_a_sent_message_acts_on_tx_frames_only() -> None:
    codec = PlantCodec(signal_map())
    sent = [codec.encode({"speed_rad_s": 1.0}, ["HstFeedbackFast", "PlantStatus"]) for _ in range(N)]
    result = drive(
        injector({"kind": "corrupt", "target": "HstFeedbackFast", **WINDOW}), N, tx=lambda k: list(sent[k])
    )
    for k, frame in enumerate(result):
        fast = [m for m in frame.tx if m.arbitration_id == FEEDBACK_FAST]
        status = [m for m in frame.tx if m.arbitration_id != FEEDBACK_FAST]
        assert status == [sent[k][1]]
        assert (fast == [sent[k][0]]) is not (20 <= k < 40)
        assert frame.rx == []


def test_bus_faults_report_what_they_did_in_the_end_event() -> None:
    hooks = injector({"kind": "drop", "target": "HstValveCmd", "probability": 1.0, **WINDOW})
    commands = command_frames()
    drive(hooks, N, rx=lambda k: [commands[k]])
    (end,) = [event for event in hooks.events() if event["event"] == "end"]
    assert end["affected"] == 20 and end["t_s"] == 0.04 and end["active_s"] == pytest.approx(0.02)


# ---------------------------------------------------------------------------------- in the loop


def test_in_the_loop_a_silent_command_drives_the_plant_safe_and_back(tmp_path: Path) -> None:
    entry = {"kind": "silent", "target": "HstValveCmd", "at_s": 0.3, "duration_s": 0.1}
    run = run_loop(injector(entry), 0.8)
    summary = run.summary
    assert summary["supervision"]["rx_timeouts"] == 1 and summary["supervision"]["recoveries"] == 1
    states = [(change["t_s"], change["state"]) for change in summary["state_changes"]]
    # The last command decoded in frame 299; three cycles later the plant is Safe. The first frame
    # after the gap (frame 400) jumps 100 counters and only re-syncs the E2E check; the next one
    # is accepted and the plant runs again.
    assert states[1:] == [(0.302, "Safe"), (0.401, "Running")]
    # Only the valve command was touched on the way in.
    for frame in run.frames:
        assert [m for m in frame.rx_out if m.arbitration_id != VALVE_CMD] == [
            m for m in frame.rx_in if m.arbitration_id != VALVE_CMD
        ]
    silent = [
        k for k, frame in enumerate(run.frames) if any(m.arbitration_id == VALVE_CMD for m in frame.rx_in)
    ]
    assert len(silent) == 800 - 1  # the controller never stopped sending: the fault dropped them


def test_the_frame_log_keeps_received_frames_as_they_arrived(tmp_path: Path) -> None:
    from hil_plant.runtime.loop import csv_header
    from hil_plant.runtime.rig import VirtualRig

    config = plant_config()
    hooks = injector({"kind": "corrupt", "target": "HstValveCmd", "at_s": 0.05, "duration_s": 0.002})
    recorder = RunRecorder(tmp_path, csv_header(config.model), channel="vcan0")
    with VirtualRig(config, hooks=hooks, recorder=recorder) as rig:
        rig.run(0.1)
        summary = rig.close()
    assert summary["bus"]["codec"]["bad_crc"] == 2
    with can.LogReader(tmp_path / FRAMES_LOG) as reader:
        received = [frame for frame in reader if frame.is_rx and frame.arbitration_id == VALVE_CMD]
    crc_ok = [frame.data[0] == e2e_crc(frame.data, 0, 4352) for frame in received]
    assert all(crc_ok)  # logged as the controller sent them: the corruption was the fault's
