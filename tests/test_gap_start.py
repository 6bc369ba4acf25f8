"""Runs that start anywhere: at the drive enable (the shaft still, the current already commanded),
mid-motion, settled. The diagnosis starts each run where its first samples say, so a clean rig is
``no_gap`` however its logs start (an effect in logs that start from rest is named in
``test_gap_floor``).

Short runs from the truth simulator (5 s fit, 3 s held out)."""

from __future__ import annotations

import numpy as np
import pytest
from cylinder_log import cylinder_inputs
from gap_quick import QUICK

from hil_plant.bench.gap_cases import Case, CaseResult, run_cases
from hil_plant.bench.gap_truth import TruthParams, simulate_truth
from hil_plant.gap.data import MeasuredRun
from hil_plant.gap.evaluate import Evaluator, Window
from hil_plant.gap.plants import gap_plant
from hil_plant.models.base import FloatArray
from hil_plant.rigs.cylinder.equations import CylinderParams
from hil_plant.rigs.hst.equations import HstParams

FAST = QUICK
CASES = [
    Case("none/rest", (), 11, "rest"),
    Case("none/moving", (), 11, "moving"),
]


@pytest.fixture(scope="module")
def results() -> dict[str, CaseResult]:
    return {r.case: r for r in run_cases(CASES, fit_s=5.0, held_s=3.0, workers=2, options=FAST)}


def test_the_truth_starts_where_it_is_told() -> None:
    n = 2000
    current = np.full(n + 2, 5.0)
    rpl = np.full(n + 2, 5e9)
    params = TruthParams()
    rest = simulate_truth(params, current, rpl, 0.01, seed=0, start="rest")
    moving = simulate_truth(params, current, rpl, 0.01, seed=0, start="moving")
    settled = simulate_truth(params, current, rpl, 0.01, seed=0)
    speed = 5
    assert rest[0, speed] == 0.0 and rest[-1, speed] > 0.5  # accelerating from standstill
    # mid-motion: on its way from the speed of a lower current to that of this one
    assert 0.5 < moving[0, speed] < settled[0, speed] - 0.5
    assert abs(settled[-1, speed] - settled[0, speed]) < 0.05
    with pytest.raises(ValueError, match="start must be one of"):
        simulate_truth(params, current, rpl, 0.01, seed=0, start="anywhere")


def test_a_run_starts_where_its_first_samples_say() -> None:
    # logged at the drive enable: 5 mA commanded, the shaft still, both ports at 50 bar
    n = 40
    readings = {
        "p_motor_in_bar": np.full(n, 50.0),
        "p_motor_out_bar": np.linspace(50.0, 49.0, n),  # already falling: read at the first sample
        "p_pump_bar": np.full(n, 10.0),
        "speed_rad_s": np.zeros(n),
        "flow_in_lpm": np.zeros(n),
    }
    inputs = {"valve_current_mA": np.full(n, 5.0), "load_resistance_Nsm5": np.full(n, 5e9)}
    run = MeasuredRun("enable", np.arange(n, dtype=np.float64) * 1e-3, inputs, readings)
    plant = gap_plant("hst")
    names = plant.model.state_names
    evaluator = Evaluator(plant, HstParams(), [run], ["speed_rad_s"])
    x0 = evaluator.initial_state(0, evaluator.base)
    assert x0[names.index("Pmi_Pa")] == pytest.approx(50e5, rel=1e-6)
    assert x0[names.index("Pmo_Pa")] == pytest.approx(50e5, rel=1e-6)
    assert x0[names.index("Ppp_Pa")] == pytest.approx(10e5, rel=1e-6)
    assert x0[names.index("omega_rad_s")] == pytest.approx(0.0, abs=1e-9)
    assert x0[names.index("spool_mA")] == pytest.approx(5.0, rel=1e-3)  # no reading: the command's
    # a withheld channel says nothing of the start: the speed is then the first input's steady one
    withheld = Evaluator(plant, HstParams(), [run], ["p_pump_bar"], start_readings=["p_pump_bar"])
    x1 = withheld.initial_state(0, withheld.base)
    assert x1[names.index("omega_rad_s")] > 5.0
    assert x1[names.index("Ppp_Pa")] == pytest.approx(10e5, rel=1e-6)


@pytest.mark.parametrize("case", ["none/rest", "none/moving"])
def test_a_clean_rig_has_no_gap_however_its_logs_start(results: dict[str, CaseResult], case: str) -> None:
    r = results[case]
    assert not r.error, r.error
    # started at the steady state of its first input instead, the rest case showed 1-2 % on every
    # signal and came out unexplained
    assert r.verdict == "no_gap", (r.verdict, r.ranking, r.gap_nominal)


CYLINDER_READINGS = ["spool_pos_pct", "p_a_bar", "p_b_bar", "p_supply_bar", "position_mm", "velocity_mm_s"]


def _cylinder_logs(command_pct: FloatArray) -> tuple[dict[str, FloatArray], dict[str, FloatArray]]:
    """(inputs, readings) of the config model's own run from 100 mm under ``command_pct`` at 1 kHz:
    what the rig would log if it matched the config."""
    n = command_pct.size
    inputs = cylinder_inputs(command_pct)
    first = MeasuredRun("model", _time_s(n), inputs, {name: np.zeros(n) for name in CYLINDER_READINGS})
    first.readings["position_mm"][:] = 100.0
    # position not compared: the config model integrates it freely from 100 mm (a compared position
    # would be set again at every INTEGRATOR_HORIZON_S)
    compared = [s for s in CYLINDER_READINGS if s != "position_mm"]
    evaluator = Evaluator(gap_plant("cylinder"), CylinderParams(), [first], compared)
    _states, readings = evaluator.simulate_run(0, evaluator.base)
    names = evaluator.model.output_names
    return inputs, {name: readings[:, names.index(name)].copy() for name in CYLINDER_READINGS}


def _time_s(n: int) -> FloatArray:
    return np.arange(n, dtype=np.float64) * 1e-3


def _position_ahead() -> tuple[Evaluator, dict[str, FloatArray], dict[str, FloatArray]]:
    """A cylinder moving out slowly under a small valve opening, its logged position running 2 mm
    ahead of what the config model integrates over 1.5 s (a rig a little faster than its model):
    (evaluator with the reference set, the log, the model's own readings)."""
    inputs, model = _cylinder_logs(np.full(1500, 3.0))
    logged = {name: np.array(series) for name, series in model.items()}
    logged["position_mm"] = logged["position_mm"] + np.linspace(0.0, 2.0, 1500)
    run = MeasuredRun("ahead", _time_s(1500), inputs, logged)
    evaluator = Evaluator(gap_plant("cylinder"), CylinderParams(), [run], CYLINDER_READINGS)
    evaluator.set_reference({})
    return evaluator, logged, model


def test_a_fit_window_starts_at_the_measured_position_not_the_reference_drift() -> None:
    # a window started from the reference trajectory would begin 2 mm off
    evaluator, logged, _model = _position_ahead()
    warm = 1000
    [window] = evaluator.window_readings([Window(0, warm, warm + 200, warm)], {})
    reference = evaluator.run_readings(0, {})
    assert logged["position_mm"][warm] - reference["position_mm"][warm] > 1.0  # the reference drifted
    assert window["position_mm"][0] == pytest.approx(logged["position_mm"][warm], abs=1e-3)
    # the states a warm-up settles start from the reference as before
    assert window["p_a_bar"][0] == pytest.approx(reference["p_a_bar"][warm], rel=1e-6)
    assert window["velocity_mm_s"][0] == pytest.approx(reference["velocity_mm_s"][warm], rel=1e-6)


def test_a_fit_window_takes_the_measured_position_again_at_its_first_compared_sample() -> None:
    # a warm-up of 0.3 s, over which the log moves 0.4 mm more than the model does: the window's
    # comparison starts where the log has the piston then, not where the warm-up carried it
    evaluator, logged, model = _position_ahead()
    warm, start = 900, 1200
    [window] = evaluator.window_readings([Window(0, start, start + 200, warm)], {})
    assert window["position_mm"][0] == pytest.approx(logged["position_mm"][start], abs=1e-3)
    # it moves on from there as the model moves: 200 samples later, by the model's own travel
    travel = model["position_mm"][start + 199] - model["position_mm"][start]
    assert window["position_mm"][199] - window["position_mm"][0] == pytest.approx(travel, rel=0.02)
    # compared from the warm-up's start instead, the same sample is where the model's travel took it
    [whole] = evaluator.window_readings([Window(0, warm, start + 200, warm)], {})
    assert abs(whole["position_mm"][start - warm] - logged["position_mm"][start]) > 0.3


def test_a_whole_run_takes_the_measured_position_again_every_horizon() -> None:
    # 4.5 s of a log running 6 mm ahead of the model: the held-out run sets the piston where the log
    # has it every INTEGRATOR_HORIZON_S, so its position error never grows past one horizon's drift
    from hil_plant.gap.evaluate import INTEGRATOR_HORIZON_S

    n = 4500
    inputs, model = _cylinder_logs(np.full(n, 1.0))
    logged = {name: np.array(series) for name, series in model.items()}
    logged["position_mm"] = logged["position_mm"] + np.linspace(0.0, 6.0, n)
    evaluator = Evaluator(
        gap_plant("cylinder"),
        CylinderParams(),
        [MeasuredRun("ahead", _time_s(n), inputs, logged)],
        CYLINDER_READINGS,
    )
    whole = evaluator.run_readings(0, {})
    horizon = round(INTEGRATOR_HORIZON_S / 1e-3)
    assert horizon == 2000
    error = logged["position_mm"] - whole["position_mm"]
    for start in (0, horizon, 2 * horizon):
        assert error[start] == pytest.approx(0.0, abs=2e-3)
    # just before each start the drift of a whole horizon: 2.67 mm
    assert error[horizon - 1] == pytest.approx(6.0 * (horizon - 1) / (n - 1), abs=0.02)
    assert float(np.max(np.abs(error))) < 2.7
    # from there the piston moves as the model moves: the speed runs on without a jump
    assert whole["velocity_mm_s"][horizon] == pytest.approx(model["velocity_mm_s"][horizon], rel=1e-3)
    # a position the diagnosis does not compare runs free, as the config model integrates it
    compared = [s for s in CYLINDER_READINGS if s != "position_mm"]
    free = Evaluator(gap_plant("cylinder"), CylinderParams(), [evaluator.runs[0]], compared)
    states, _readings = free.simulate_run(0, free.base)
    position_m = states[:, free.model.state_names.index("position_m")]
    steps_m = np.diff(position_m)
    assert abs(steps_m[horizon - 1] - steps_m[horizon - 2]) < 1e-7  # no jump at the horizon
    pinned, _readings = evaluator.simulate_run(0, evaluator.base)
    pinned_m = pinned[:, free.model.state_names.index("position_m")]
    jump_m = pinned_m[horizon] - pinned_m[horizon - 1] - (pinned_m[horizon - 1] - pinned_m[horizon - 2])
    assert 1e3 * jump_m == pytest.approx(error[horizon - 1], abs=0.01)


def test_a_position_reading_weighs_no_more_in_a_fit_than_the_largest_gap() -> None:
    # the gap scales weigh each signal's residual; a cylinder's position, the integral of its
    # speed, keeps a scale of at least a quarter of the largest signal's
    from hil_plant.gap.windows import INTEGRATOR_SCALE_SHARE, set_gap_scale

    n = 1500
    inputs, logged = _cylinder_logs(3.0 * np.sin(np.arange(n) * 2e-3 * np.pi))
    logged["p_a_bar"] = logged["p_a_bar"] * 1.1 + 1.0  # a large gap on one pressure only
    run = MeasuredRun("rig", _time_s(n), inputs, logged)
    evaluator = Evaluator(gap_plant("cylinder"), CylinderParams(), [run], CYLINDER_READINGS)
    assert evaluator.integrator_readings() == ["position_mm"]
    readings = evaluator.set_reference({})
    set_gap_scale(evaluator, [run], readings, [Window(0, 0, n, 0)], CYLINDER_READINGS)
    largest = evaluator.gap_scale["p_a_bar"]
    assert largest == max(evaluator.gap_scale.values()) and largest > 0.05
    assert evaluator.gap_scale["position_mm"] == pytest.approx(INTEGRATOR_SCALE_SHARE * largest)
    # the other signals keep their own gap (twice the noise floor at least)
    assert evaluator.gap_scale["p_b_bar"] < INTEGRATOR_SCALE_SHARE * largest


def test_a_run_logged_in_motion_starts_with_its_lines_carrying_the_motor_flow() -> None:
    # the motor turning at a constant current, the lines' fluid inertia on (line_dynamics): at the
    # first sample each line carries what the valve passes. Held level with its port, a line would
    # start empty of flow, and the first milliseconds would spike the outlet by a hundred bar
    plant = gap_plant("hst")
    names = plant.model.state_names
    n, dt_s = 300, 1e-3
    inputs = {"valve_current_mA": np.full(n, 5.0), "load_resistance_Nsm5": np.full(n, 5e9)}
    time_s = np.arange(n, dtype=np.float64) * dt_s
    signals = ["p_motor_in_bar", "p_motor_out_bar", "p_pump_bar", "speed_rad_s", "flow_in_lpm"]
    lines = {"gap_line_inertance_kg_m4": 4.0e8}
    # the log: the model with its lines, settled at the first input with every state free
    blank = MeasuredRun("settled", time_s, inputs, {s: np.zeros(n) for s in signals})
    settled = Evaluator(plant, HstParams(), [blank], signals, start_readings=[]).run_readings(0, lines)
    run = MeasuredRun("moving", time_s, inputs, {s: np.array(v) for s, v in settled.items()})
    evaluator = Evaluator(plant, HstParams(), [run], signals)
    x0 = evaluator.initial_state(0, evaluator.param_array(lines))
    assert run.readings["speed_rad_s"][0] > 10.0
    q_motor_m3_s = run.readings["flow_in_lpm"][0] / 6.0e4
    assert x0[names.index("q_line_a_m3_s")] == pytest.approx(q_motor_m3_s, rel=0.02)
    assert x0[names.index("q_line_b_m3_s")] > 0.5 * q_motor_m3_s  # the outlet returns most of it
    model = evaluator.run_readings(0, lines)
    for s in ("p_motor_in_bar", "p_motor_out_bar"):
        assert np.max(np.abs(model[s] - run.readings[s])) < 0.05  # bar, over the first 0.3 s


#: the seals' bristles (friction_stiction's bristle form): 60 N of breakaway above the rig's 15 N
BRISTLES = {
    "gap_bristle_excess_N": 60.0,
    "gap_bristle_stiffness_N_m": 1.0e6,
    "gap_bristle_damping_Ns_m": 1.0e3,
}


def _still_piston(load_N: float, n: int = 400) -> tuple[MeasuredRun, FloatArray]:
    """A log of the bristle model's cylinder, its valve shut 0.3 s after a small opening and left
    3 s to come to rest against ``load_N``: (the last ``n`` samples as a run, their states)."""
    total = 3000 + n
    command = np.zeros(total)
    command[:300] = 2.0
    inputs = cylinder_inputs(command, load_N)
    blank = MeasuredRun("blank", _time_s(total), inputs, {s: np.zeros(total) for s in CYLINDER_READINGS})
    compared = [s for s in CYLINDER_READINGS if s != "position_mm"]
    generator = Evaluator(gap_plant("cylinder"), CylinderParams(), [blank], compared, start_readings=[])
    states, readings = generator.simulate_run(0, generator.param_array(BRISTLES))
    names = generator.model.output_names
    logged = {s: readings[-n:, names.index(s)].copy() for s in CYLINDER_READINGS}
    run = MeasuredRun("still", _time_s(n), {k: v[-n:] for k, v in inputs.items()}, logged)
    return run, states[-n:]


def test_a_piston_logged_at_rest_starts_with_its_seals_holding_the_net_force() -> None:
    # 300 N against the piston, the chambers settled by the valve's null leakage: the seals hold
    # the remaining net force, below their 75 N of breakaway, and it stays still. The bristles' own
    # equation says nothing of their force at rest (their rate is zero at zero speed); left at zero,
    # the piston slips in its first milliseconds where the log has it still
    run, states = _still_piston(300.0)
    evaluator = Evaluator(gap_plant("cylinder"), CylinderParams(), [run], CYLINDER_READINGS)
    names = evaluator.model.state_names
    held_N = states[0, names.index("bristle_force_N")]
    assert 30.0 < held_N < 70.0 and abs(states[0, names.index("velocity_m_s")]) < 1e-4
    x0 = evaluator.initial_state(0, evaluator.param_array(BRISTLES))
    assert x0[names.index("bristle_force_N")] == pytest.approx(held_N, abs=0.5)
    model = evaluator.run_readings(0, BRISTLES)
    assert float(np.max(np.abs(model["velocity_mm_s"] - run.readings["velocity_mm_s"]))) < 0.05
    # a fit window from the first sample starts the same way
    evaluator.set_reference({})
    [window] = evaluator.window_readings([Window(0, 0, 200, 0)], BRISTLES)
    assert float(np.max(np.abs(window["velocity_mm_s"] - run.readings["velocity_mm_s"][:200]))) < 0.05


def test_a_piston_logged_creeping_at_breakaway_creeps_on() -> None:
    # no load: the valve's null leakage pushes the piston at the seals' breakaway, and it creeps at
    # about a millimetre a second. Its bore pressure read 0.03 bar high (0.6 N, a transducer's
    # everyday error) puts the balance a little above the friction of its measured speed: started
    # there it creeps on, 0.02 mm/s off the log at most; cut at that friction it ran 0.22 mm/s off
    run, states = _still_piston(0.0)
    names = gap_plant("cylinder").model.state_names
    creep_mm_s = 1e3 * states[0, names.index("velocity_m_s")]
    assert 0.3 < creep_mm_s < 5.0
    run.readings["p_a_bar"] = run.readings["p_a_bar"] + 0.03
    evaluator = Evaluator(gap_plant("cylinder"), CylinderParams(), [run], CYLINDER_READINGS)
    model = evaluator.run_readings(0, BRISTLES)
    assert float(np.max(np.abs(model["velocity_mm_s"] - run.readings["velocity_mm_s"]))) < 0.05


def test_seals_hold_no_more_than_their_breakaway_and_nothing_without_the_bristle_form() -> None:
    # the piston logged still with 300 N against it, and the model told it has 200 N more: more
    # than the 75 N the seals hold, so they start at their breakaway and the piston moves
    run, _states = _still_piston(300.0)
    run.inputs["load_force_N"] = run.inputs["load_force_N"] - 200.0
    evaluator = Evaluator(gap_plant("cylinder"), CylinderParams(), [run], CYLINDER_READINGS)
    names = evaluator.model.state_names
    x0 = evaluator.initial_state(0, evaluator.param_array(BRISTLES))
    assert x0[names.index("bristle_force_N")] == pytest.approx(15.0 + 60.0)
    assert float(np.max(evaluator.run_readings(0, BRISTLES)["velocity_mm_s"])) > 1.0
    # the form off: the bristles carry nothing and the rig's Coulomb term stands
    bare = evaluator.initial_state(0, evaluator.base)
    assert bare[names.index("bristle_force_N")] == 0.0


def test_a_shaft_logged_still_starts_with_its_bristles_holding_the_net_torque() -> None:
    # the hst's motor stopped by a 0.1 mA current after a 5 mA run: the valve's small opening turns
    # it with 4.4 N m, which its bristles hold (breakaway 2.5 + 5 N m), and the shaft stays still.
    # The start's settling finds that torque for this rig even without the balance (the solver's
    # motion within each step presses the bristles until they hold); the cylinder's settling did
    # not (75 N where 61 N held it), and the balance keeps both right
    signals = ["p_motor_in_bar", "p_motor_out_bar", "p_pump_bar", "speed_rad_s", "flow_in_lpm"]
    bristles = {"gap_bristle_excess_Nm": 5.0}
    total, n = 4000, 400
    current = np.full(total, 0.1)
    current[:500] = 5.0
    inputs = {"valve_current_mA": current, "load_resistance_Nsm5": np.full(total, 5e9)}
    plant = gap_plant("hst")
    blank = MeasuredRun("blank", _time_s(total), inputs, {s: np.zeros(total) for s in signals})
    generator = Evaluator(plant, HstParams(), [blank], signals, start_readings=[])
    states, readings = generator.simulate_run(0, generator.param_array(bristles))
    names, outputs = plant.model.state_names, plant.model.output_names
    held_Nm = states[-n, names.index("bristle_torque_Nm")]
    assert 3.0 < held_Nm < 6.0 and abs(states[-n, names.index("omega_rad_s")]) < 1e-6
    logged = {s: readings[-n:, outputs.index(s)].copy() for s in signals}
    run = MeasuredRun("still", _time_s(n), {k: v[-n:] for k, v in inputs.items()}, logged)
    evaluator = Evaluator(plant, HstParams(), [run], signals)
    x0 = evaluator.initial_state(0, evaluator.param_array(bristles))
    assert x0[names.index("bristle_torque_Nm")] == pytest.approx(held_Nm, abs=0.05)
    model = evaluator.run_readings(0, bristles)
    assert float(np.max(np.abs(model["speed_rad_s"]))) < 0.01


#: the load's hysteretic friction (load_friction, Bouc-Wen): a 10 N m yield after 0.05 rad
LOAD_YIELD = {"gap_load_yield_Nm": 10.0, "gap_load_yield_angle_rad": 0.05}


def test_a_shaft_logged_still_starts_with_its_load_holding_the_net_torque() -> None:
    # the hst's motor stopped by a 0.1 mA current after a 5 mA run, its load's yield holding the
    # valve's small torque: the Bouc-Wen state z is balanced so that the load holds the net torque
    # (|z| <= 1), as the bristles are. Its own rate says nothing of it at rest (z' = 0 at w = 0),
    # and left at zero the shaft would turn in its first milliseconds where the log has it still
    signals = ["p_motor_in_bar", "p_motor_out_bar", "p_pump_bar", "speed_rad_s", "flow_in_lpm"]
    total, n = 4000, 400
    current = np.full(total, 0.1)
    current[:500] = 5.0
    inputs = {"valve_current_mA": current, "load_resistance_Nsm5": np.full(total, 5e9)}
    plant = gap_plant("hst")
    blank = MeasuredRun("blank", _time_s(total), inputs, {s: np.zeros(total) for s in signals})
    generator = Evaluator(plant, HstParams(), [blank], signals, start_readings=[])
    states, readings = generator.simulate_run(0, generator.param_array(LOAD_YIELD))
    names, outputs = plant.model.state_names, plant.model.output_names
    held_z = states[-n, names.index("load_z")]
    assert 0.05 < abs(held_z) < 0.9 and abs(states[-n, names.index("omega_rad_s")]) < 2e-3
    logged = {s: readings[-n:, outputs.index(s)].copy() for s in signals}
    run = MeasuredRun("still", _time_s(n), {k: v[-n:] for k, v in inputs.items()}, logged)
    evaluator = Evaluator(plant, HstParams(), [run], signals)
    x0 = evaluator.initial_state(0, evaluator.param_array(LOAD_YIELD))
    assert x0[names.index("load_z")] == pytest.approx(held_z, abs=0.02)
    model = evaluator.run_readings(0, LOAD_YIELD)
    assert float(np.max(np.abs(model["speed_rad_s"] - run.readings["speed_rad_s"]))) < 0.05
    # the form off: z carries nothing
    assert evaluator.initial_state(0, evaluator.base)[names.index("load_z")] == 0.0


def test_a_shaft_logged_turning_starts_with_its_load_sliding() -> None:
    # turning at a constant 5 mA: the load slides, z at its sliding value sign(w) = 1, not balanced
    # to whatever holds the measured speed's rate at zero
    signals = ["p_motor_in_bar", "p_motor_out_bar", "p_pump_bar", "speed_rad_s", "flow_in_lpm"]
    n = 300
    inputs = {"valve_current_mA": np.full(n, 5.0), "load_resistance_Nsm5": np.full(n, 5e9)}
    plant = gap_plant("hst")
    blank = MeasuredRun("blank", _time_s(n), inputs, {s: np.zeros(n) for s in signals})
    settled = Evaluator(plant, HstParams(), [blank], signals, start_readings=[]).run_readings(0, LOAD_YIELD)
    run = MeasuredRun("turning", _time_s(n), inputs, {s: np.array(v) for s, v in settled.items()})
    evaluator = Evaluator(plant, HstParams(), [run], signals)
    x0 = evaluator.initial_state(0, evaluator.param_array(LOAD_YIELD))
    assert run.readings["speed_rad_s"][0] > 10.0
    assert x0[plant.model.state_names.index("load_z")] == 1.0
    model = evaluator.run_readings(0, LOAD_YIELD)
    assert float(np.max(np.abs(model["speed_rad_s"] - run.readings["speed_rad_s"]))) < 0.05
