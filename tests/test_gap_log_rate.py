"""Logs as a bench records them, at its own rate. A log sampled slower than the fits' 1 ms step is
integrated in sub-steps of at most that step (``GapPlant.fit_step_s``), each sample interval's
inputs the mean of the samples either side of it where they are smooth, and a command's step placed
within its interval where the readings' response puts it (``data.interval_inputs``), so a rig that
matches its model still matches it logged at 200 Hz. Before, such a log was one 5 ms step per sample
with the command held from the sample that showed it: a clean cylinder's diagnosis at 200 Hz
diverged (a ZeroDivisionError out of the solver), and at 500 Hz it named two effects on a clean rig;
then, with every interval the mean of its ends, a clean hst at 200 Hz (whose bench steps its valve
at the log's ticks) was a gap: each step spread over the interval before it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from cylinder_log import cylinder_inputs
from gap_quick import QUICK

from hil_plant.bench.gap_cases import Case, case_data, family_cases
from hil_plant.gap.data import MeasuredRun, interval_inputs
from hil_plant.gap.diagnosis import diagnose
from hil_plant.gap.evaluate import Evaluator
from hil_plant.gap.metrics import nrmse
from hil_plant.gap.plants import GapPlant, gap_plant
from hil_plant.models.base import FloatArray
from hil_plant.rigs.cylinder.equations import CylinderParams
from hil_plant.rigs.hst.equations import HstParams

READINGS = ("spool_pos_pct", "p_a_bar", "p_b_bar", "p_supply_bar", "velocity_mm_s")
EVERY = 5  # 1 kHz to 200 Hz


def _run(time_s: FloatArray, command_pct: FloatArray, readings: dict[str, FloatArray]) -> MeasuredRun:
    return MeasuredRun("log", time_s, cylinder_inputs(command_pct), readings)


def _readings(plant: GapPlant, run: MeasuredRun) -> dict[str, FloatArray]:
    evaluator = Evaluator(plant, CylinderParams(), [run], list(READINGS))
    _states, readings = evaluator.simulate_run(0, evaluator.base)
    names = evaluator.model.output_names
    return {name: readings[: run.n, names.index(name)] for name in READINGS}


def _decimated(run: MeasuredRun, every: int) -> MeasuredRun:
    return MeasuredRun(
        run.path,
        run.time_s[::every].copy(),
        {name: values[::every].copy() for name, values in run.inputs.items()},
        {name: values[::every].copy() for name, values in run.readings.items()},
    )


def test_a_sweep_logged_at_200_hz_is_followed_as_at_1_khz() -> None:
    plant = gap_plant("cylinder")
    n = 3200
    time_s = np.arange(n, dtype=np.float64) * 1e-3
    command = 40.0 * np.sin(2.0 * np.pi * (0.5 * time_s + 2.0 * time_s * time_s))  # 0.5 Hz to 13 Hz
    # no readings at the start but the position: the rig starts settled at the first command
    start = {name: np.full(n, np.nan) for name in READINGS}
    start["position_mm"] = np.full(n, 100.0)
    # the rig as the model says, integrated in quarter-millisecond steps and logged at 1 kHz
    fine = _readings(dataclasses.replace(plant, substeps=4), _run(time_s, command, start))
    logged = _decimated(_run(time_s, command, {**fine, "position_mm": start["position_mm"]}), EVERY)

    assert Evaluator(plant, CylinderParams(), [logged], list(READINGS)).substeps_for(logged.dt_s) == 5
    model = _readings(plant, logged)
    errors = {name: nrmse(logged.readings[name], model[name], name=name) for name in READINGS}
    # held from the sample that shows it, in one 5 ms step (the plant told that is its step)
    held = _readings(dataclasses.replace(plant, fit_step_s=EVERY * 1e-3), logged)
    held_errors = {name: nrmse(logged.readings[name], held[name], name=name) for name in READINGS}
    for name in READINGS:
        assert errors[name] < 0.25 * held_errors[name], (errors, held_errors)
    # the pressures and the speed within half a per cent of their span, noise-free
    assert max(errors[name] for name in ("p_a_bar", "p_b_bar", "velocity_mm_s")) < 0.005, errors


@pytest.mark.parametrize("dt_s", [1e-3, 0.5e-3, 1.0e-3 + 1e-15, 1.05e-3])
def test_a_log_at_1_khz_or_faster_keeps_one_step_per_sample_and_its_inputs_as_logged(dt_s: float) -> None:
    plant = gap_plant("cylinder")
    n = 10
    command = np.arange(n, dtype=np.float64)
    run = _run(np.arange(n, dtype=np.float64) * dt_s, command, {name: np.zeros(n) for name in READINGS})
    evaluator = Evaluator(plant, CylinderParams(), [run], list(READINGS))
    assert evaluator.substeps_for(dt_s) == 1
    column = plant.model.input_names.index("valve_cmd_pct")
    np.testing.assert_array_equal(evaluator.inputs[0][:, column], command)


def test_a_200_hz_log_s_inputs_are_the_means_of_the_samples_either_side() -> None:
    plant = gap_plant("cylinder")
    n = 6
    command = np.array([0.0, 0.0, 40.0, 40.0, 10.0, 10.0])
    run = _run(np.arange(n, dtype=np.float64) * 5e-3, command, {name: np.zeros(n) for name in READINGS})
    evaluator = Evaluator(plant, CylinderParams(), [run], list(READINGS))
    column = plant.model.input_names.index("valve_cmd_pct")
    np.testing.assert_array_equal(evaluator.inputs[0][:, column], [0.0, 20.0, 40.0, 25.0, 10.0, 10.0])


def test_a_clean_cylinder_logged_at_200_hz_has_no_gap() -> None:
    # the benchmark's clean cylinder (its truth simulator, its noise), four samples of every five
    # dropped: a bench logging at 200 Hz
    case = next(c for c in family_cases("cylinder", 0) if c.name == "cyl_none_0")
    data = case_data(case)
    runs = [_decimated(run, EVERY) for run in data.runs]
    diagnosis = diagnose(gap_plant(data.plant), data.config, runs, QUICK)
    assert diagnosis.verdict == "no_gap", diagnosis.nominal_held_out.per_signal
    assert any("logged every 5 ms" in note and "5 sub-steps" in note for note in diagnosis.notes)


def test_a_step_acts_from_where_within_its_sample_the_readings_put_it() -> None:
    # a ramp and a step of 10 logged at sample 3 (the interval 2 -> 3 holds the step)
    ramp = np.arange(7, dtype=np.float64)
    step = np.array([0.0, 0.0, 0.0, 10.0, 10.0, 10.0, 10.0])
    samples = np.column_stack([ramp, step])
    # the readings still on their line at sample 3, bent from there on: the step came at sample 3
    at_sample = np.array([[0.0], [0.0], [0.0], [0.0], [5.0], [7.5], [8.75]])
    held = interval_inputs(samples, at_sample)
    np.testing.assert_array_equal(held[:, 0], [0.5, 1.5, 2.5, 3.5, 4.5, 5.5, 6.0])  # the means
    np.testing.assert_array_equal(held[:, 1], [0.0, 0.0, 0.0, 10.0, 10.0, 10.0, 10.0])
    # bent at sample 3 already (4 off the line), hardly more at 4 (1): the step came early in the
    # interval, 4 / 5 of it after the step
    early = interval_inputs(samples, np.array([[0.0], [0.0], [0.0], [4.0], [7.0], [8.5], [9.25]]))
    assert early[2, 1] == pytest.approx(8.0)
    # readings that say nothing (flat, or none): the step at the interval's middle, on average
    assert interval_inputs(samples, np.zeros((7, 1)))[2, 1] == pytest.approx(5.0)
    assert interval_inputs(samples, np.zeros((7, 0)))[2, 1] == pytest.approx(5.0)


HST_READINGS = ("p_motor_in_bar", "p_motor_out_bar", "p_pump_bar", "speed_rad_s", "flow_in_lpm")


def test_the_hst_model_logged_at_200_hz_follows_its_valve_steps_as_at_1_khz() -> None:
    # the library's hst, its valve stepped every 0.4 s at the log's ticks and swept between: its own
    # readings at 1 kHz, every fifth kept
    plant = gap_plant("hst")
    n = 3200
    time_s = np.arange(n, dtype=np.float64) * 1e-3
    stepped = (np.arange(n) // 400) % 2 == 1
    current = 3.0 + 1.5 * np.sin(2.0 * np.pi * 1.5 * time_s) + np.where(stepped, 2.5, 0.0)
    inputs = {"valve_current_mA": current, "load_resistance_Nsm5": np.full(n, 5e9)}
    blank = MeasuredRun("blank", time_s, inputs, {s: np.zeros(n) for s in HST_READINGS})
    fine = Evaluator(plant, HstParams(), [blank], list(HST_READINGS), start_readings=[]).run_readings(0, {})
    logged = _decimated(MeasuredRun("log", time_s, inputs, {s: np.array(v) for s, v in fine.items()}), EVERY)
    model = Evaluator(plant, HstParams(), [logged], list(HST_READINGS)).run_readings(0, {})
    errors = {s: nrmse(logged.readings[s], model[s], name=s) for s in HST_READINGS}
    assert max(errors.values()) < 0.004, errors
    # every interval the mean of its ends, each step acts half a sample early: the pressures tens of
    # bar off the log at the sample that shows it
    column = plant.model.input_names.index("valve_current_mA")
    evaluator = Evaluator(plant, HstParams(), [logged], list(HST_READINGS))
    matrix = evaluator.inputs[0]
    matrix[:-1, column] = 0.5 * (
        logged.inputs["valve_current_mA"][:-1] + logged.inputs["valve_current_mA"][1:]
    )
    spread = evaluator.run_readings(0, {})
    spread_error = nrmse(logged.readings["p_motor_in_bar"], spread["p_motor_in_bar"], name="p_motor_in_bar")
    assert spread_error > 5.0 * errors["p_motor_in_bar"], (spread_error, errors)


def test_a_clean_hst_logged_at_500_hz_has_no_gap() -> None:
    # the benchmark's hst (its truth simulator, its noise, its valve stepped at the log's ticks),
    # every other sample kept. Each step spread over the interval before it, the re-fit left 0.8 %
    # on the motor's pressures and sensor_delay ranked first
    case = Case("none", (), 0)
    data = case_data(case, fit_s=8.0, held_s=4.8)
    runs = [_decimated(run, 2) for run in data.runs]
    diagnosis = diagnose(gap_plant("hst"), data.config, runs, QUICK)
    assert diagnosis.verdict == "no_gap", (
        [r.effects for r in diagnosis.ranking],
        diagnosis.gap_nominal_refit,
    )
