"""The cylinder truth simulator of the blind benchmark (hil_plant.bench.gap_truth_cylinder): written
apart from the library's cylinder, it must still be the same rig where no effect is hidden, and each
hidden effect it makes must show in the logs."""

from __future__ import annotations

import numpy as np
import pytest

from hil_plant.bench.gap_cases import family_cases
from hil_plant.bench.gap_cases_cylinder import CYLINDER_FORMS, CYLINDER_STRONG, cylinder_case_runs
from hil_plant.bench.gap_truth import TABLE_STEP_S
from hil_plant.bench.gap_truth_cylinder import (
    TRANSDUCERS,
    CylinderTruthParams,
    _line_port_pressure,
    cylinder_excitation,
    cylinder_readings,
    simulate_cylinder_truth,
)
from hil_plant.gap.metrics import nrmse
from hil_plant.rigs.cylinder.equations import CYLINDER, CylinderParams
from hil_plant.solver.simulate import Solver, steady_state

DT_S = 1.0e-3


def test_the_clean_truth_cylinder_is_the_library_cylinder_within_a_percent() -> None:
    truth = CylinderTruthParams()
    command, force = cylinder_excitation("load_steps", 3.0, np.random.default_rng(4))
    command = np.repeat(command[::10], 10)[: command.size]
    force = np.repeat(force[::10], 10)[: force.size]
    states = simulate_cylinder_truth(truth, command, force, 3.0, start="settled", position_m=0.1)
    physical = {k: v[::10] for k, v in cylinder_readings(states).items()}
    n = physical["position_mm"].size - 1
    u = np.zeros((n, CYLINDER.n_inputs))
    u[:, 0] = command[:: round(DT_S / TABLE_STEP_S)][:n]
    u[:, 1] = truth.mass
    u[:, 2] = force[:: round(DT_S / TABLE_STEP_S)][:n]
    u[:, 3] = 100.0
    params = CylinderParams(initial_position_m=float(states[0, 2]))
    x0 = steady_state(CYLINDER, params, np.array([0.0, truth.mass, force[0], 100.0]))
    _, readings, done = Solver(CYLINDER, params, DT_S, 3).run(x0, u)
    assert done == n
    for k, name in enumerate(CYLINDER.output_names):
        difference = physical[name][1 : n + 1] - readings[1 : n + 1, k]
        rms = float(np.sqrt(np.mean(difference**2)))
        # the same physics in other numerics (orifice regularisation, relief corner, friction sign):
        # within 1 % of the reading's range, or below its transducer's noise where the range is small
        # (the supply sits on its relief valve, a few tenths of a bar wide)
        allowed = max(0.01 * float(np.ptp(physical[name])), TRANSDUCERS[name][0])
        assert rms < allowed, (name, rms, allowed)
    assert np.ptp(physical["position_mm"]) > 20.0  # the piston moved: not a comparison of rests


@pytest.mark.parametrize("effect_id", sorted(CYLINDER_STRONG))
def test_every_hidden_cylinder_effect_changes_the_held_out_log(effect_id: str) -> None:
    hidden = ((effect_id, 1.0, ""),)
    # short runs: 0.2 s to fit (unused), 2 s held out
    _, with_effect = cylinder_case_runs("c", hidden, seed=31, noisy=False, fit_s=0.2, held_s=2.0)
    _, without = cylinder_case_runs("c", hidden, seed=31, noisy=False, effects=False, fit_s=0.2, held_s=2.0)
    size = max(
        nrmse(with_effect.readings[s], without.readings[s], float(np.ptp(without.readings[s])) or 1.0)
        for s in without.readings
    )
    assert size > 0.01, size  # above the benchmark's detectability threshold at full strength


def test_a_drawn_case_is_the_same_from_its_seed() -> None:
    first = cylinder_case_runs("c", (("valve_dead_band", 0.5, ""),), seed=8, fit_s=1.0, held_s=1.0)
    again = cylinder_case_runs("c", (("valve_dead_band", 0.5, ""),), seed=8, fit_s=1.0, held_s=1.0)
    for a, b in zip(first, again, strict=True):
        for name in a.readings:
            np.testing.assert_array_equal(a.readings[name], b.readings[name])
    # another seed draws another rig, excitation and start
    other = cylinder_case_runs("c", (("valve_dead_band", 0.5, ""),), seed=9, fit_s=1.0, held_s=1.0)
    assert not np.array_equal(first[0].inputs["valve_cmd_pct"], other[0].inputs["valve_cmd_pct"])


def test_a_step_run_draws_the_supply_below_its_relief_where_a_worn_pump_shows() -> None:
    # at the steps' 2-5 % the relief passes what the cylinder does not take, and a worn pump reads
    # as a lower relief setting; the fast moves ask more than the pump delivers
    command, force = cylinder_excitation("steps", 12.0, np.random.default_rng(5))
    assert 30.0 <= float(np.max(np.abs(command))) <= 60.0 + 5.0
    command = np.repeat(command[::10], 10)[: command.size]
    force = np.repeat(force[::10], 10)[: force.size]
    supply_bar = {}
    for wear in (0.0, 0.35):
        truth = CylinderTruthParams(pump_wear=wear)
        states = simulate_cylinder_truth(truth, command, force, 12.0, start="settled", position_m=0.1)
        readings = cylinder_readings(states)
        supply_bar[wear] = readings["p_supply_bar"]
    crack_bar = CylinderTruthParams().crack / 1e5
    assert float(np.min(supply_bar[0.0])) < 0.8 * crack_bar
    # the worn pump sags further and refills slower: more than a relief setting a bar lower would
    sag = supply_bar[0.0] - supply_bar[0.35]
    assert float(np.max(sag)) > 3.0 * float(np.median(sag))


def test_the_truth_hose_loses_its_laminar_and_turbulent_drop_in_series_with_the_metering_edge() -> None:
    # the closed form against its own definition: the edge passes q = K sqrt(p_P - p_fed) and the
    # hose loses R_l q + R_t q|q| of the pump's pressure, in either direction
    gain, laminar, turbulent = 0.3 * 10.0 / 60000.0 / np.sqrt(35e5), 8e9, 1.2e14
    for p_fed in (20e5, 70e5):
        p_port = _line_port_pressure(57e5, gain, p_fed, laminar, turbulent)
        q = gain * np.sign(p_port - p_fed) * np.sqrt(abs(p_port - p_fed))
        assert 57e5 - p_port == pytest.approx(laminar * q + turbulent * q * abs(q), rel=1e-9)
        assert abs(57e5 - p_port) > 0.5e5  # a drop a gauge shows: not a no-op
    assert _line_port_pressure(57e5, gain, 20e5, 0.0, 0.0) == 57e5
    assert _line_port_pressure(57e5, 0.0, 20e5, laminar, turbulent) == 57e5  # shut: no flow, no loss


def test_the_hose_family_changes_the_fast_moves_and_not_the_gauge_s_steady_reading() -> None:
    # the pump's gauge reads upstream of the hose: in the few per cent of the steps the hose passes
    # a tenth of its rated flow and loses nothing a gauge shows; the fast moves draw it down
    hidden = (("supply_pressure_droop", 1.0, "line"),)
    fit, _ = cylinder_case_runs("c", hidden, seed=33, noisy=False, fit_s=4.5, held_s=0.2)
    fit_clean, _ = cylinder_case_runs("c", hidden, seed=33, noisy=False, effects=False, fit_s=4.5, held_s=0.2)
    moved = np.abs(fit.readings["position_mm"] - fit_clean.readings["position_mm"])
    fast = np.abs(fit_clean.readings["velocity_mm_s"]) > 100.0
    assert np.any(fast)
    # the hose slows the fast move: a piston behind by more than the position transducer's noise
    assert float(np.max(moved)) > 20 * TRANSDUCERS["position_mm"][0]
    command = fit.inputs["valve_cmd_pct"]
    small = np.abs(command) < 6.0
    settled = small & ~np.convolve(fast, np.ones(400), "same").astype(bool)
    assert np.any(settled)
    velocity_change = np.abs(fit.readings["velocity_mm_s"] - fit_clean.readings["velocity_mm_s"])
    assert float(np.median(velocity_change[settled])) < TRANSDUCERS["velocity_mm_s"][0]


def test_the_truth_accumulator_holds_the_supply_up_in_a_fast_move_down_to_its_precharge() -> None:
    command, force = cylinder_excitation("steps", 6.0, np.random.default_rng(5))
    command = np.repeat(command[::10], 10)[: command.size]
    force = np.repeat(force[::10], 10)[: force.size]
    lowest = {}
    for gas_m3 in (0.0, 4e-5):
        truth = CylinderTruthParams(accumulator_gas_m3=gas_m3, accumulator_precharge_Pa=30e5)
        states = simulate_cylinder_truth(truth, command, force, 6.0, start="settled", position_m=0.1)
        lowest[gas_m3] = float(np.min(cylinder_readings(states)["p_supply_bar"]))
    assert lowest[0.0] < 57.0 - 15.0  # the bare pump's node sags in a fast move
    assert lowest[4e-5] > lowest[0.0] + 10.0
    # with the precharge above the whole range of the supply, the bladder stays empty: no change
    empty = CylinderTruthParams(accumulator_gas_m3=4e-5, accumulator_precharge_Pa=70e5)
    states = simulate_cylinder_truth(empty, command, force, 6.0, start="settled", position_m=0.1)
    assert float(np.min(cylinder_readings(states)["p_supply_bar"])) == pytest.approx(lowest[0.0], abs=1e-9)


def test_the_cylinder_forms_family_hides_each_form_at_four_strengths() -> None:
    cases = family_cases("cylinder_forms")
    assert [c.name for c in cases] == [
        f"cyl_supply_pressure_droop~{form}@{level:g}"
        for form in ("line", "accumulator")
        for level in (0.5, 0.7, 0.85, 1.0)
    ]
    assert [(effect_id, form) for effect_id, form in CYLINDER_FORMS] == [
        ("supply_pressure_droop", "line"),
        ("supply_pressure_droop", "accumulator"),
    ]
    assert {c.family for c in cases} == {"cylinder_forms"}
    assert [c.hidden[0].form for c in cases] == ["line"] * 4 + ["accumulator"] * 4
    assert len({c.seed for c in cases}) == 8


def test_the_benchmark_header_and_figures_say_the_cylinder_s_own_run_lengths() -> None:
    from hil_plant.bench.gap import _family_lengths, _run_lengths

    # each family's figures carry its own lengths (the JSON said the hst's for a cylinder run)
    assert _family_lengths("cylinder", 16.0, 9.6) == (12.0, 8.0)
    assert _family_lengths("cylinder_forms", 16.0, 9.6) == (12.0, 8.0)
    assert _family_lengths("hst_starts", 16.0, 9.6) == (16.0, 9.6)

    alone = _run_lengths(family_cases("cylinder_forms"), 16.0, 9.6)
    assert alone == "cylinder fit run 12 s, held-out run 8 s"
    both = _run_lengths(family_cases("hst_model_form") + family_cases("cylinder"), 16.0, 9.6)
    assert both == "fit run 16 s, held-out run 9.6 s; cylinder fit run 12 s, held-out run 8 s"


def test_the_library_bristles_at_the_truth_s_values_follow_a_run_logged_creeping_at_breakaway() -> None:
    # The benchmark's case with its seals' LuGre friction at full strength, logged "settled": its
    # valve's null leakage keeps the piston creeping at 1.3 mm/s with the seals at breakaway. The
    # library's bristle form at the truth's values (rig and friction) must follow the held-out run
    # to within the transducers' noise of the truth itself: its speed is 0.39 % NRMSE off the
    # truth's, the log's own noise 0.48 %. Started with the bristles where the start's settling put
    # them, a newton off the balance, it slipped in the first second: 3.0 % off
    import dataclasses

    from hil_plant.bench.gap_cases_cylinder import draw
    from hil_plant.bench.gap_truth import SensorModel
    from hil_plant.gap.evaluate import Evaluator
    from hil_plant.gap.options import Options
    from hil_plant.gap.plants import gap_plant
    from hil_plant.gap.start import compared_signals

    seed = 2121
    drawn = draw(seed)
    assert drawn.start == "settled" and drawn.held_kind == "sweep"
    hidden = (("friction_stiction", 1.0, ""),)
    runs = list(cylinder_case_runs("stiction", hidden, seed))
    _, oracle = cylinder_case_runs("stiction", hidden, seed, noisy=False)
    rig = drawn.rig
    params = dataclasses.replace(
        CylinderParams(),
        V01_m3=rig.V01,
        V02_m3=rig.V02,
        pump_flow_m3_s=rig.Qs,
        valve_tau_s=rig.tau,
        valve_rated_flow_m3_s=rig.Qn,
        coulomb_N=rig.Fc,
        viscous_Ns_m=rig.visc,
        bulk_modulus_Pa=rig.beta,
        A1_m2=rig.A1,
        A2_m2=rig.A2,
    )
    lugre = CYLINDER_STRONG["friction_stiction"](1.0, rig, SensorModel())[0]
    bristles = {
        "gap_bristle_excess_N": lugre.lugre_excess_N,
        "gap_stribeck_speed_m_s": lugre.lugre_stribeck_m_s,
        "gap_bristle_stiffness_N_m": lugre.lugre_sigma0_N_m,
        "gap_bristle_damping_Ns_m": lugre.lugre_sigma1_Ns_m,
    }
    plant = gap_plant("cylinder")
    signals = compared_signals(plant, runs, Options())
    evaluator = Evaluator(plant, params, runs, signals)
    held = runs[1]  # the held-out run: a sweep through zero from the creeping start
    model = evaluator.run_readings(1, bristles)
    speed = "velocity_mm_s"
    assert 0.5 < held.readings[speed][0] < 3.0  # creeping, mm/s
    # the speed's NRMSE against the noise-free truth, and the log's own against it (its noise)
    off_truth = nrmse(oracle.readings[speed][: held.n], model[speed][: held.n], name=speed)
    noise = nrmse(held.readings[speed], oracle.readings[speed][: held.n], name=speed)
    assert off_truth < noise, (off_truth, noise)
