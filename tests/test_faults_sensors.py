"""Sensor faults change exactly the reading they target, in the frames they are active, and
nothing else: by hand through the hooks, and in the plant loop against a fault-free run."""

from __future__ import annotations

import numpy as np
import pytest
from test_faults_support import (
    FRAME_S,
    HandFrame,
    active_frames,
    decode_signals,
    drive,
    frames_of,
    injector,
    run_loop,
)

from hil_plant.bus.codec import FrameCodec
from hil_plant.rigs.hst.equations import HST

SPEED = "speed_rad_s"
HST_FEEDBACK_FAST = 0x180
PLANT_STATUS = 0x1A0


def true_readings(k: int) -> dict[str, float]:
    """Readings that change every frame, so a held or faulted value shows."""
    return {name: 10.0 * (i + 1) + 0.1 * k for i, name in enumerate(HST.output_names)}


def run(entry: dict[str, object], frames: int = 60, seed: int = 0) -> list[HandFrame]:
    return drive(injector(entry, seed=seed), frames, readings=true_readings)


def sent(result: list[HandFrame], name: str = SPEED) -> np.ndarray:
    return np.array([frame.readings[name] for frame in result])


def truth(frames: int, name: str = SPEED) -> np.ndarray:
    return np.array([true_readings(k)[name] for k in range(frames)])


def assert_only_target_changed(result: list[HandFrame], name: str = SPEED) -> None:
    for k, frame in enumerate(result):
        for other, value in true_readings(k).items():
            if other != name:
                assert frame.readings[other] == value, (k, other)
        assert frame.readings["plant_state"] == 1 and frame.readings["rx_timeout"] == 0


WINDOW = {"at_s": 0.02, "duration_s": 0.02}  # frames 20..39
ACTIVE = slice(20, 40)


def test_bias_adds_its_offset_only_while_active() -> None:
    result = run({"kind": "bias", "target": SPEED, "offset": 2.5, **WINDOW})
    difference = sent(result) - truth(60)
    np.testing.assert_allclose(difference[ACTIVE], 2.5)
    assert np.all(difference[:20] == 0) and np.all(difference[40:] == 0)
    assert active_frames(result) == list(range(20, 40))
    assert_only_target_changed(result)


def test_bias_ramps_in_linearly() -> None:
    result = run({"kind": "bias", "target": SPEED, "offset": 10.0, "at_s": 0.01, "ramp_s": 0.01})
    difference = sent(result) - truth(60)
    # level = (t - start) / ramp_s: 0 at the start frame, 1 from ten frames on
    np.testing.assert_allclose(difference[10:21], np.arange(11) * 1.0, atol=1e-9)
    np.testing.assert_allclose(difference[21:], 10.0)


def test_gain_scales_the_reading() -> None:
    result = run({"kind": "gain", "target": SPEED, "factor": 0.5, **WINDOW})
    np.testing.assert_allclose(sent(result)[ACTIVE], 0.5 * truth(60)[ACTIVE])
    np.testing.assert_array_equal(sent(result)[40:], truth(60)[40:])
    assert_only_target_changed(result)


def test_drift_grows_at_its_rate_and_stops_at_max_offset() -> None:
    result = run({"kind": "drift", "target": SPEED, "rate_per_s": 100.0, "max_offset": 1.0, "at_s": 0.01})
    difference = sent(result) - truth(60)
    np.testing.assert_allclose(difference[10:20], 100.0 * np.arange(10) * FRAME_S, atol=1e-9)
    np.testing.assert_allclose(difference[20:], 1.0)
    assert_only_target_changed(result)


def test_noise_is_seeded_zero_mean_with_its_std() -> None:
    entry = {"kind": "noise", "target": SPEED, "std": 0.5, "at_s": 0.0}
    first = sent(drive(injector(entry, seed=3), 2000, readings=true_readings)) - truth(2000)
    again = sent(drive(injector(entry, seed=3), 2000, readings=true_readings)) - truth(2000)
    other = sent(drive(injector(entry, seed=4), 2000, readings=true_readings)) - truth(2000)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    assert abs(first.mean()) < 0.05
    assert first.std() == pytest.approx(0.5, rel=0.1)
    assert_only_target_changed(drive(injector(entry, seed=3), 50, readings=true_readings))


def test_noise_of_one_entry_does_not_change_when_another_entry_is_added() -> None:
    entry = {"kind": "noise", "target": SPEED, "std": 0.5, "at_s": 0.0}
    alone = sent(drive(injector(entry, seed=3), 100, readings=true_readings))
    other = {"kind": "noise", "target": "p_pump_bar", "std": 0.5, "at_s": 0.0}
    with_other = sent(drive(injector(entry, other, seed=3), 100, readings=true_readings))
    np.testing.assert_array_equal(alone, with_other)


def test_stuck_holds_the_last_value_sent_or_a_given_value() -> None:
    result = run({"kind": "stuck", "target": SPEED, **WINDOW})
    values = sent(result)
    assert np.all(values[ACTIVE] == truth(60)[19])  # the value sent in the frame before
    np.testing.assert_array_equal(values[40:], truth(60)[40:])
    assert_only_target_changed(result)
    given = sent(run({"kind": "stuck", "target": SPEED, "value": -3.0, **WINDOW}))
    assert np.all(given[ACTIVE] == -3.0)


def test_stuck_from_the_first_frame_holds_the_first_value() -> None:
    values = sent(run({"kind": "stuck", "target": SPEED, "at_s": 0.0}))
    assert np.all(values == truth(60)[0])


def test_dropout_repeats_the_last_value_sent() -> None:
    always = sent(run({"kind": "dropout", "target": SPEED, **WINDOW}))
    assert np.all(always[ACTIVE] == truth(60)[19])
    result = drive(
        injector({"kind": "dropout", "target": SPEED, "probability": 0.5, "at_s": 0.0}, seed=1),
        2000,
        readings=true_readings,
    )
    values = sent(result)
    held = values[1:] == values[:-1]
    assert 0.4 < held.mean() < 0.6
    # a frame either repeats the one before or is the truth: never anything else
    fresh = ~np.concatenate([[False], held])
    np.testing.assert_array_equal(values[fresh], truth(2000)[fresh])
    assert_only_target_changed(result[:100])


def test_quantisation_rounds_to_its_step() -> None:
    result = run({"kind": "quantisation", "target": SPEED, "step": 0.5, **WINDOW})
    values = sent(result)[ACTIVE]
    np.testing.assert_allclose(values / 0.5, np.round(values / 0.5), atol=1e-12)
    assert np.all(np.abs(values - truth(60)[ACTIVE]) <= 0.25 + 1e-12)
    assert_only_target_changed(result)


def test_out_of_range_clamp_sends_a_finite_value_one_span_beyond_the_dbc_range() -> None:
    high = sent(run({"kind": "out_of_range", "target": SPEED, **WINDOW}))
    low = sent(run({"kind": "out_of_range", "target": SPEED, "side": "low", **WINDOW}))
    # HstFeedbackFast.Speed: [-500, 500] rad/s
    assert np.all(high[ACTIVE] == 1500.0) and np.all(low[ACTIVE] == -1500.0)


def test_a_dbc_signal_name_targets_its_canonical_reading() -> None:
    result = run({"kind": "bias", "target": "HstFeedbackSlow.PPump", "offset": 1.0, **WINDOW})
    assert_only_target_changed(result, "p_pump_bar")


# ---------------------------------------------------------------------------------- in the loop

OPEN_LOOP_S = 0.3
LOOP_WINDOW = {"at_s": 0.1, "duration_s": 0.1}


@pytest.fixture(scope="module")
def fault_free() -> object:
    return run_loop(None, OPEN_LOOP_S, controller=False)


def test_in_the_loop_a_sensor_fault_changes_only_its_signal_on_the_bus(fault_free: object) -> None:
    faulted = run_loop(
        injector({"kind": "bias", "target": SPEED, "offset": 3.0, **LOOP_WINDOW}),
        OPEN_LOOP_S,
        controller=False,
    )
    clean = fault_free
    assert isinstance(clean, type(faulted))
    # The plant itself is untouched: the true readings are those of the fault-free run.
    for a, b in zip(faulted.frames, clean.frames, strict=True):
        assert {**a.readings_in, "active_faults": 0} == b.readings_in
    # On the bus only HstFeedbackFast differs (its speed; the CRC follows), in the active frames.
    by_id = {frame.arbitration_id for frame in clean.captured}
    for frame_id in by_id - {HST_FEEDBACK_FAST, PLANT_STATUS}:
        assert frames_of(faulted.captured, frame_id) == frames_of(clean.captured, frame_id), hex(frame_id)
    codec = FrameCodec(
        faulted.rig.settings.signal_map, tx_messages=[], rx_messages=["HstFeedbackFast", "PlantStatus"]
    )
    speeds_faulted = [
        decode_signals(HST_FEEDBACK_FAST, data)["Speed"]
        for data in frames_of(faulted.captured, HST_FEEDBACK_FAST)
    ]
    speeds_clean = [
        decode_signals(HST_FEEDBACK_FAST, data)["Speed"]
        for data in frames_of(clean.captured, HST_FEEDBACK_FAST)
    ]
    difference = np.array(speeds_faulted) - np.array(speeds_clean)
    assert np.count_nonzero(np.abs(difference - 3.0) < 0.021) == 100  # frames 100..199, 0.02 rad/s LSB
    assert np.count_nonzero(np.abs(difference) > 0.021) == 100
    # PlantStatus carries bit 0 in ActiveFaults while the fault is active, and only then.
    statuses = [codec.decode(frame) for frame in faulted.captured if frame.arbitration_id == PLANT_STATUS]
    assert all(name == "PlantStatus" for name in statuses)
    bits = [
        decode_signals(PLANT_STATUS, data)["ActiveFaults"]
        for data in frames_of(faulted.captured, PLANT_STATUS)
    ]
    # Status every 20 ms from frame 0: frames 100, 120, .., 180 fall in the window
    assert bits == [0] * 5 + [1] * 5 + [0] * 5
    assert faulted.summary["bus"]["codec"]["saturations"] == clean.summary["bus"]["codec"]["saturations"]


def test_in_the_loop_out_of_range_is_clamped_and_counted_by_the_codec(fault_free: object) -> None:
    faulted = run_loop(
        injector({"kind": "out_of_range", "target": SPEED, **LOOP_WINDOW}), OPEN_LOOP_S, controller=False
    )
    assert faulted.summary["bus"]["codec"]["saturations"][SPEED] == 100
    assert faulted.summary["state"] == "Init"  # finite, so no Fault (Init: no controller)
    assert faulted.rig.bench_codec.counters.out_of_range == 0  # clamped to 500: a valid frame


def test_in_the_loop_raw_max_makes_the_receiver_reject_the_frame() -> None:
    faulted = run_loop(
        injector({"kind": "out_of_range", "target": SPEED, "mode": "raw_max", **LOOP_WINDOW}),
        OPEN_LOOP_S,
        controller=False,
    )
    # The bench decodes every HstFeedbackFast frame: the 100 with raw 0x7FFF fail its range check.
    assert faulted.rig.bench_codec.counters.out_of_range == 100
    assert faulted.rig.bench_codec.counters.bad_crc == 0
    raw = [
        int.from_bytes(data[2:4], "little", signed=True)
        for data in frames_of(faulted.captured, HST_FEEDBACK_FAST)
    ]
    assert raw[100:200] == [0x7FFF] * 100 and 0x7FFF not in raw[:100] + raw[200:]
