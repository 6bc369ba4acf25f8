"""Triggers and ends fire at the right frame, in simulated time: at_s, when, after, on_bench,
duration_s, until, delay_s, repeat; the events and the ActiveFaults bits say so."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest
from test_faults_support import active_frames, decode_signals, drive, injector, run_loop

from hil_plant.rigs.hst.equations import HST

SPEED = "speed_rad_s"
PLANT_STATUS = 0x1A0


def bias(**trigger: Any) -> dict[str, Any]:
    return {"kind": "bias", "target": "p_pump_bar", "offset": 1.0, **trigger}


def ramp_readings(k: int) -> dict[str, float]:
    """The speed reading of frame k is k rad/s."""
    return {**{name: 0.0 for name in HST.output_names}, SPEED: float(k)}


def frames_active(*entries: dict[str, Any], frames: int = 100, bit: int = 0, **kw: Any) -> list[int]:
    return active_frames(drive(injector(*entries), frames, readings=ramp_readings, **kw), bit)


def test_at_s_starts_at_the_first_frame_at_or_after_it_and_duration_ends_on_the_grid() -> None:
    assert frames_active(bias(at_s=0.012, duration_s=0.005)) == [12, 13, 14, 15, 16]
    assert frames_active(bias(at_s=0.0125, duration_s=0.005)) == [13, 14, 15, 16, 17]
    assert frames_active(bias(at_s=0.0, duration_s=0.0004)) == [0]  # at least the one frame
    assert frames_active(bias(at_s=0.09)) == list(range(90, 100))  # permanent


def test_when_fires_in_the_frame_after_the_value_that_satisfies_it() -> None:
    # The speed of frame k is seen by the schedule at the start of frame k + 1 (in the loop that
    # reading is the state at t of frame k + 1).
    assert frames_active(bias(when="speed_rad_s > 30", duration_s=0.01)) == list(range(32, 42))
    assert frames_active(bias(when="speed_rad_s > 30", delay_s=0.005, duration_s=0.002)) == [37, 38]
    assert frames_active(bias(when="t >= 0.05", duration_s=0.002)) == [50, 51]


def test_when_on_a_command_and_a_trigger_fires_once() -> None:
    def commands(k: int) -> dict[str, float]:
        return {
            "valve_current_mA": 4.0 if 10 <= k < 20 or 50 <= k < 60 else 0.0,
            "load_resistance_Nsm5": 5.0e9,
        }

    result = drive(injector(bias(when="valve_current_mA > 3", duration_s=0.005)), 100, commands=commands)
    assert active_frames(result) == [11, 12, 13, 14, 15]  # not again at frame 51


def test_until_ends_the_first_frame_it_holds_checked_from_the_frame_after_the_start() -> None:
    assert frames_active(bias(at_s=0.01, until="speed_rad_s >= 20")) == list(range(10, 21))
    # true already at the start: still active for the start frame
    assert frames_active(bias(at_s=0.03, until="speed_rad_s >= 20")) == [30]
    # duration and until: whichever comes first
    assert frames_active(bias(at_s=0.01, until="speed_rad_s >= 20", duration_s=0.003)) == [10, 11, 12]


def test_after_follows_the_start_or_the_end_of_another_entry_within_the_same_frame() -> None:
    result = drive(
        injector(
            bias(id="c", after="b"),  # listed first: order in the script does not matter
            bias(id="a", at_s=0.01, duration_s=0.01),
            bias(id="b", after="a", duration_s=0.005),
            bias(id="d", after="a", after_edge="end", delay_s=0.002, duration_s=0.003),
        ),
        40,
        readings=ramp_readings,
    )
    assert active_frames(result, 0) == list(range(10, 40))
    assert active_frames(result, 1) == list(range(10, 20))
    assert active_frames(result, 2) == list(range(10, 15))
    assert active_frames(result, 3) == [22, 23, 24]


def test_repeat_starts_each_period_after_the_one_before() -> None:
    entry = bias(at_s=0.01, duration_s=0.002, repeat={"count": 3, "period_s": 0.01})
    assert frames_active(entry) == [10, 11, 20, 21, 30, 31]
    hooks = injector(entry)
    drive(hooks, 100)
    starts = [(e["t_s"], e["reason"]) for e in hooks.events() if e["event"] == "start"]
    assert starts == [(0.01, "at_s 0.01"), (0.02, "repeat 2 of 3"), (0.03, "repeat 3 of 3")]


def test_a_repeat_due_while_still_active_is_skipped_and_recorded() -> None:
    entry = bias(at_s=0.0, until="speed_rad_s >= 14", repeat={"count": 3, "period_s": 0.01})
    hooks = injector(entry)
    result = drive(hooks, 40, readings=ramp_readings)
    # until holds from frame 15 on; the repeat due at frame 10 finds it active and is skipped, the
    # one at frame 20 starts and ends after its one frame (until is true again at once)
    assert active_frames(result) == [*range(15), 20]
    events = [(e["t_s"], e["event"]) for e in hooks.events()]
    assert (0.01, "skipped") in events and (0.02, "start") in events


def test_bench_trigger_switches_on_and_off_in_the_frame_that_decoded_it() -> None:
    entry = bias(on_bench=4)
    result = drive(injector(entry), 40, bench={10: (4, True, 0.0), 20: (4, False, 0.0), 30: (4, True, 0.0)})
    assert active_frames(result, 4) == [*range(10, 20), *range(30, 40)]


def test_bench_value_sets_the_magnitude_and_a_bad_one_is_refused() -> None:
    hooks = injector(bias(on_bench=4, bench_value=True))
    result = drive(hooks, 30, bench={10: (4, True, 7.5), 20: (4, True, 2.0)})
    pump = [frame.readings["p_pump_bar"] - 4.0 for frame in result]  # drive's default reading is 4
    assert pump[9] == 0.0 and pump[10] == 7.5 and pump[19] == 7.5 and pump[20] == 2.0
    hooks = injector({"kind": "dropout", "target": SPEED, "on_bench": 4, "bench_value": True})
    drive(hooks, 20, bench={10: (4, True, 2.0)})
    (error,) = [e for e in hooks.events() if e["event"] == "error"]
    assert "FaultValue for probability: 2 is outside [0, 1]" in error["reason"]
    assert hooks.active_ids == [hooks.script.entries[0].id]  # on with its own probability


def test_bench_delay_can_be_cancelled_and_unknown_ids_are_recorded() -> None:
    hooks = injector(bias(on_bench=4, delay_s=0.01))
    result = drive(
        hooks, 40, bench={5: (4, True, 0.0), 8: (4, False, 0.0), 20: (4, True, 0.0), 25: (9, True, 0.0)}
    )
    assert active_frames(result, 4) == list(range(30, 40))
    kinds = [e["event"] for e in hooks.events()]
    assert kinds.count("cancelled") == 1 and kinds.count("bench_unknown") == 1
    assert hooks.bench_unknown == 1


def test_bits_of_several_active_entries_are_ored() -> None:
    result = drive(injector(bias(at_s=0.0, bit=3), bias(at_s=0.01, bit=20), bias(at_s=0.02, bit=3)), 30)
    assert (
        result[5].bits == 1 << 3
        and result[15].bits == (1 << 3) | (1 << 20)
        and result[25].bits == result[15].bits
    )


def test_a_failing_kind_is_counted_and_the_others_go_on() -> None:
    hooks = injector(
        bias(id="broken", at_s=0.0), {"kind": "gain", "target": SPEED, "factor": 2.0, "at_s": 0.0}
    )

    def explode(*args: Any) -> None:
        raise RuntimeError("sensor model bug")

    hooks.script.entries[0].kind.apply_readings = explode  # type: ignore[method-assign,assignment]
    result = drive(hooks, 10, readings=ramp_readings)
    assert [frame.readings[SPEED] for frame in result] == [2.0 * k for k in range(10)]
    assert hooks.errors == 10
    errors = [e for e in hooks.events() if e["event"] == "error"]
    assert len(errors) == 5  # recorded for the first few only, all counted
    assert errors[0]["id"] == "broken" and "RuntimeError: sensor model bug" in errors[0]["reason"]


def test_events_are_json_with_plant_time_and_a_run_can_be_repeated() -> None:
    hooks = injector(
        bias(at_s=0.01, duration_s=0.01), {"kind": "noise", "target": SPEED, "std": 1.0, "at_s": 0.0}
    )
    first = drive(hooks, 30)
    events = hooks.events()
    second = drive(hooks, 30)  # on_start resets the schedule and reseeds
    assert [f.readings for f in first] == [f.readings for f in second]
    assert hooks.events() == events
    text = json.dumps(events)
    assert '"event": "start"' in text and '"t_s": 0.01' in text and '"t_s": 0.02' in text
    assert events[-1]["event"] == "active" and events[-1]["kind"] == "noise"


# ---------------------------------------------------------------------------------- in the loop


def test_in_the_loop_a_bench_fault_trigger_switches_the_fault_and_the_status_bit() -> None:
    bench = [
        (0.1, "FaultTrigger", {"fault_id": 6, "fault_on": 1, "fault_value": 4.0}),
        (0.2, "FaultTrigger", {"fault_id": 6, "fault_on": 0, "fault_value": 0.0}),
    ]
    hooks = injector({"kind": "bias", "target": SPEED, "offset": 1.0, "on_bench": 6, "bench_value": True})
    run = run_loop(hooks, 0.3, bench=bench)
    # Sent by the bench after frame 100, decoded in frame 101; off the same way.
    assert [k for k, frame in enumerate(run.frames) if frame.bits] == list(range(101, 201))
    offsets = [frame.readings_out[SPEED] - frame.readings_in[SPEED] for frame in run.frames]
    assert set(np.round(offsets[101:201], 9)) == {4.0} and set(offsets[:101] + offsets[201:]) == {0.0}
    statuses = [
        decode_signals(PLANT_STATUS, frame.data)["ActiveFaults"]
        for frame in run.captured
        if frame.arbitration_id == PLANT_STATUS
    ]
    # PlantStatus every 20 frames: five of them fall in frames 101..200
    assert statuses == [0] * 5 + [1 << 6] * 5 + [0] * 5
    assert [(e["t_s"], e["event"]) for e in run.events()] == [(0.101, "start"), (0.201, "end")]
    assert run.summary["bench"]["fault_triggers"] == 2


def test_in_the_loop_a_condition_fires_on_the_true_state_at_the_frame_time() -> None:
    clean = run_loop(None, 0.3)
    speed = clean.column("readings_in", SPEED)  # frame k: the state at (k + 1) ms
    first_above = next(k for k, value in enumerate(speed) if value > 45.0)
    hooks = injector({"kind": "stuck", "target": SPEED, "when": "speed_rad_s > 45", "duration_s": 0.05})
    run = run_loop(hooks, 0.3)
    (start,) = run.events("start")
    assert start["t_s"] == pytest.approx((first_above + 1) * 1e-3)
    # up to the start the two runs are the same plant
    assert run.column("readings_in", SPEED)[: first_above + 1] == speed[: first_above + 1]
