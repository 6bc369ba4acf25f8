"""Every example in configs/faults/ against the in-process reference controller, in simulated time:
the fault shows in the controller's response or in the plant's safe state, as its comment says."""

from __future__ import annotations

import itertools
import json
import os
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from test_faults_support import LoopRun, plant_config, run_loop

from hil_plant.cli import main
from hil_plant.faults import load_fault_script
from hil_plant.runtime.loop import STATE_NAMES

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "configs" / "faults"
SPEED = "speed_rad_s"
VALVE = "valve_current_mA"
SAFE = next(code for code, name in STATE_NAMES.items() if name == "Safe")
_channels = itertools.count()


def example(name: str, duration_s: float = 3.0, plant: str = "hst", **kw: object) -> LoopRun:
    hooks = load_fault_script(EXAMPLES / f"{name}.yaml", plant_config(plant))
    return run_loop(hooks, duration_s, plant=plant, **kw)  # type: ignore[arg-type]


@cache
def baseline(plant: str = "hst", duration_s: float = 3.0) -> LoopRun:
    bench = CYLINDER_STEP if plant == "cylinder" else ()
    return run_loop(None, duration_s, plant=plant, bench=bench)


def series(run: LoopRun, name: str, where: str = "readings_in") -> np.ndarray:
    return np.array(run.column(where, name))


def test_baseline_tracks_the_setpoint() -> None:
    speed = series(baseline(), SPEED)
    assert np.all(np.abs(speed[500:] - 50.0) < 0.05)


def test_stuck_speed_sensor_winds_the_controller_up_and_the_motor_runs_away() -> None:
    run = example("hst_speed_sensor_stuck")
    (start,) = run.events("start")
    (end,) = run.events("end")
    begin, stop = round(start["t_s"] * 1000), round(end["t_s"] * 1000)
    assert stop - begin == 1000
    sent, true = series(run, SPEED, "readings_out"), series(run, SPEED)
    assert len(set(sent[begin:stop])) == 1 and 45.0 < sent[begin] < 46.0  # frozen near 45 rad/s
    assert true[begin:stop].max() > 150.0  # the motor runs away meanwhile
    current = series(run, VALVE, "commands_out")
    assert current[begin:stop].max() == pytest.approx(15.0)  # the controller's limit
    assert abs(true[-1] - 50.0) < 0.5  # and recovers once it sees the speed again


def test_motor_leak_costs_valve_current_the_controller_supplies() -> None:
    run = example("hst_motor_leak")
    current, clean = series(run, VALVE, "commands_out"), series(baseline(), VALVE, "commands_out")
    assert current[-1] > clean[-1] + 0.7
    speed = series(run, SPEED)
    assert abs(speed[-1] - 50.0) < 0.1
    assert 1.0 > 50.0 - speed[1000:].min() > 0.2  # a dip while the leak ramps in
    np.testing.assert_array_equal(speed[:1000], series(baseline(), SPEED)[:1000])


def test_supply_drop_makes_the_controller_open_the_valve_and_overshoot_after() -> None:
    run = example("hst_supply_drop")
    current, speed = series(run, VALVE, "commands_out"), series(run, SPEED)
    assert current[1900] > 8.0  # about twice the 4.2 mA of 50 rad/s at 100 bar
    assert 40.0 < speed[1000:2000].min() < 47.0
    assert speed[2000:2500].max() > 58.0  # the wound-up integral when the pressure returns
    assert abs(speed[-1] - 50.0) < 0.5


def test_silent_command_puts_the_plant_in_its_safe_state_and_back() -> None:
    run = example("hst_command_silent")
    states = [(change["t_s"], change["state"]) for change in run.summary["state_changes"]]
    assert states[1:] == [(1.002, "Safe"), (1.201, "Running")]
    applied = series(run, VALVE, "commands_out")
    assert np.all(applied[1002:1201] == 0.0)  # the safe valve command
    sent_state = series(run, "plant_state", "readings_out")
    assert np.all(sent_state[1002:1201] == SAFE) and np.all(
        series(run, "rx_timeout", "readings_out")[1002:1201] == 1
    )
    assert run.rig.bench_readings["plant_state"] == 1  # the bench saw it running again
    assert abs(series(run, SPEED)[-1] - 50.0) < 0.5


def test_babbling_node_breaks_the_e2e_sequence_and_stops_the_motor() -> None:
    run = example("hst_babbling_node")
    codec = run.summary["bus"]["codec"]
    assert codec["counter_jump"] > 500 and codec["bad_crc"] == 0
    speed = series(run, SPEED)
    assert speed[1400:1500].max() < 5.0  # the babbler's 0 mA won often enough
    applied = series(run, VALVE, "commands_out")
    assert np.mean(applied[1100:1500] == 0.0) > 0.5
    assert abs(speed[-1] - 50.0) < 0.5


def test_combined_scenario_runs_its_chain_and_a_bench_trigger_adds_the_bias() -> None:
    bench = [(2.0, "FaultTrigger", {"fault_id": 9, "fault_on": 1, "fault_value": 3.0})]
    run = example("hst_combined", bench=bench)
    starts = [(event["id"], event["t_s"]) for event in run.events("start")]
    assert starts == [
        ("speed_noise", 0.5),
        ("command_loss", 1.0),
        ("motor_leak", 1.3),
        ("supply_sag", 1.6),
        ("pressure_bias", 2.001),
    ]
    bits = [frame.bits for frame in run.frames]
    assert bits[700] == 0b1 and bits[1100] == 0b11 and bits[1700] == 0b1101 and bits[2500] == 0b1000000101
    offset = series(run, "p_motor_in_bar", "readings_out") - series(run, "p_motor_in_bar")
    assert set(np.round(offset[2001:], 9)) == {3.0} and set(offset[:2001]) == {0.0}
    assert run.summary["supervision"]["rx_timeouts"] > 5  # the lost commands
    assert abs(series(run, SPEED)[2900:].mean() - 50.0) < 0.5  # and still in control at the end
    json.dumps(run.summary["fault_events"])


CYLINDER_STEP = ((1.0, "CylSetpoint", {"position_setpoint_mm": 60.0}),)


def test_air_in_oil_with_a_heavy_load_makes_the_cylinder_loop_ring() -> None:
    run = example("cylinder_air_in_oil_heavy_load", 1.6, plant="cylinder", bench=CYLINDER_STEP)
    clean = baseline("cylinder", 1.6)
    position, reference = series(run, "position_mm"), series(clean, "position_mm")
    # fault-free: the step from 120 to 60 mm goes one way; faulted: it swings back past the start
    assert np.all(np.diff(reference[1000:1300]) < 0.05)
    assert position[1000:1600].max() > 125.0
    pressure, pressure_clean = series(run, "p_a_bar"), series(clean, "p_a_bar")
    assert np.ptp(pressure[1050:1300]) > 5 * np.ptp(pressure_clean[1050:1300])


def test_weak_pump_slows_the_cylinder_and_starves_the_supply() -> None:
    run = example("cylinder_weak_pump", 1.6, plant="cylinder", bench=CYLINDER_STEP)
    clean = baseline("cylinder", 1.6)

    def time_to_80_mm_s(result: LoopRun) -> float:
        position = series(result, "position_mm")
        return float(np.argmax(position[1000:] < 80.0)) * 1e-3

    assert time_to_80_mm_s(run) > 1.5 * time_to_80_mm_s(clean)
    assert (
        series(run, "p_supply_bar")[1000:1300].min() < 20.0 < series(clean, "p_supply_bar")[1000:1300].min()
    )


def test_an_example_through_hil_plant_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    channel = f"hil_plant_faults_examples_{os.getpid()}_{next(_channels)}"
    status = main(
        [
            "run",
            "--json",
            "--interface",
            "virtual",
            "--channel",
            channel,
            "--simulated-time",
            "--duration",
            "1.5",
            "--faults",
            str(EXAMPLES / "hst_command_silent.yaml"),
            "--log",
            str(tmp_path),
        ]
    )
    assert status == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [event["event"] for event in summary["fault_events"]] == ["start", "end"]
    assert summary["supervision"]["rx_timeouts"] == 1
    assert json.loads((tmp_path / "summary.json").read_text())["fault_events"] == summary["fault_events"]
    header = (tmp_path / "signals.csv").read_text().splitlines()[0].split(",")
    assert "active_faults" in header


HST_LOAD_STEP = ((2.0, "HstLoadSetpoint", {"load_resistance_Nsm5": 2.0e10}),)


def test_an_effect_of_the_rig_library_switched_on_by_a_script_makes_the_speed_loop_ring() -> None:
    """``kind: effect``: the valve_dynamics effect (the gap library's form) attached for the run and
    ramped in; before it starts the run is the fault-free one bit for bit."""
    run = example("hst_valve_dynamics_effect", 3.0, bench=HST_LOAD_STEP)
    clean = run_loop(None, 3.0, bench=HST_LOAD_STEP)
    assert run.summary["effects"] == ["valve_dynamics"]
    speed, reference = series(run, SPEED), series(clean, SPEED)
    np.testing.assert_array_equal(speed[:1000], reference[:1000])
    assert reference[2000:].min() > 48.0
    assert speed[2000:2500].min() < 40.0
    pressure = series(run, "p_motor_in_bar")
    assert np.ptp(pressure[2000:2500]) > 5 * np.ptp(series(clean, "p_motor_in_bar")[2000:2500])
