"""The flow laws of the library's hydraulic effects (leakage, supply, lines, loading valve): each
family at its null is the bare rig bit for bit, each member does what its law says in the composed
plant, and a member's shape is recovered from a short simulated run."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from hil_plant.effects.load_valve_nonlinear import orifice_law_flow, throttle_flow
from hil_plant.gap.data import MeasuredRun
from hil_plant.gap.evaluate import Evaluator, Window
from hil_plant.gap.fit import fit
from hil_plant.gap.plants import gap_plant
from hil_plant.models.base import ModelParams, PlantModel
from hil_plant.models.flow_law import power_law_flow, regularised_power
from hil_plant.rigs.cylinder import effects as cylinder_effects
from hil_plant.rigs.cylinder.equations import CYLINDER, CylinderParams
from hil_plant.rigs.hst import effects as hst_effects
from hil_plant.rigs.hst.equations import HST, HstParams
from hil_plant.solver.simulate import Solver, steady_state

DT = 1.0e-3
FLOW_LAW_EFFECTS = ("leakage_change", "supply_pressure_droop", "line_dynamics", "load_valve_nonlinear")


def _hst_inputs(model: PlantModel, n: int) -> np.ndarray:
    """Current steps through zero, a sine, a load step and a reversal."""
    t = np.arange(n) * DT
    u = np.tile(np.asarray(model.input_defaults, dtype=np.float64), (n, 1))
    u[:, 0] = 3.0 + 5.0 * (t > 0.1) - 10.0 * (t > 0.3) + 2.0 * np.sin(2 * np.pi * 6 * t) * (t > 0.2)
    u[:, 1] = 5e9 * (1.0 + 2.0 * (t > 0.25))
    return u


def _cylinder_inputs(model: PlantModel, n: int) -> np.ndarray:
    """Square-wave steps of the valve with a sine on them, a mass and a force step."""
    t = np.arange(n) * DT
    u = np.tile(np.asarray(model.input_defaults, dtype=np.float64), (n, 1))
    u[:, 0] = 30.0 * np.sign(np.sin(2 * np.pi * 4.0 * t)) + 10.0 * np.sin(2 * np.pi * 9.0 * t)
    u[:, 1] = 10.0 + 20.0 * (t > 0.2)
    u[:, 2] = 200.0 * (t > 0.3)
    return u


def _trajectory(
    model: PlantModel, params: ModelParams, u: np.ndarray, n_rig: int, substeps: int
) -> np.ndarray:
    x0 = steady_state(model, params, u[0], frame_s=DT, substeps=substeps)
    states, readings, done = Solver(model, params, DT, substeps).run(x0, u)
    assert done == u.shape[0]
    return np.hstack([readings, states[:, :n_rig]])


@pytest.mark.parametrize("effect_id", FLOW_LAW_EFFECTS)
def test_each_hst_flow_law_family_at_its_null_is_the_bare_hst_bit_for_bit(effect_id: str) -> None:
    n = 400
    model = hst_effects.attach((effect_id,)).model
    bare = _trajectory(HST, HstParams(), _hst_inputs(HST, n), HST.n_states, 2)
    composed = _trajectory(model, model.params_type(), _hst_inputs(model, n), HST.n_states, 2)
    np.testing.assert_array_equal(composed, bare)
    assert np.ptp(bare[:, HST.output_names.index("speed_rad_s")]) > 20.0  # the shaft moved both ways


@pytest.mark.parametrize("effect_id", ("leakage_change", "supply_pressure_droop"))
def test_each_cylinder_flow_law_family_at_its_null_is_the_bare_cylinder_bit_for_bit(effect_id: str) -> None:
    n = 400
    model = cylinder_effects.attach((effect_id,)).model
    nominal = CylinderParams(pid_enabled=False)
    bare = _trajectory(CYLINDER, nominal, _cylinder_inputs(CYLINDER, n), CYLINDER.n_states, 3)
    params = model.params_type(**vars(nominal))
    composed = _trajectory(model, params, _cylinder_inputs(model, n), CYLINDER.n_states, 3)
    np.testing.assert_array_equal(composed, bare)
    assert np.ptp(bare[:, CYLINDER.output_names.index("velocity_mm_s")]) > 20.0


# ------------------------------------------------------------------------------------------------
# the law between laminar and turbulent


def test_a_power_law_path_passes_its_conductance_at_the_reference_drop_and_scales_as_its_exponent() -> None:
    g, p_ref, dp_lam = 2.0e-12, 50e5, 1e4
    for exponent in (0.5, 0.7, 1.0):
        assert power_law_flow(g, p_ref, p_ref, exponent, dp_lam) == pytest.approx(g * p_ref, rel=1e-12)
        q = power_law_flow(g, 10e5, p_ref, exponent, dp_lam)
        assert power_law_flow(g, 40e5, p_ref, exponent, dp_lam) == pytest.approx(4.0**exponent * q, rel=1e-12)
        assert power_law_flow(g, -10e5, p_ref, exponent, dp_lam) == -q  # a clearance passes either way
    # turbulent: four times the drop, twice the flow; laminar: exactly G dp
    assert power_law_flow(g, 80e5, p_ref, 0.5, dp_lam) == pytest.approx(
        2.0 * power_law_flow(g, 20e5, p_ref, 0.5, dp_lam), rel=1e-12
    )
    assert power_law_flow(g, 37e5, p_ref, 1.0, dp_lam) == g * 37e5


@pytest.mark.parametrize("exponent", [0.5, 0.62, 0.9])
def test_the_power_law_is_smooth_through_zero_with_a_finite_slope(exponent: float) -> None:
    ratio_lam = 0.01
    # C1 at the transition: value and slope of the odd cubic meet the power's
    for side in (1.0, -1.0):
        edge = side * ratio_lam
        below, above = regularised_power(edge * (1 - 1e-9), ratio_lam, exponent), abs(edge) ** exponent
        assert abs(below) == pytest.approx(above, rel=1e-7)
    h = 1e-7 * ratio_lam
    inner = (
        regularised_power(ratio_lam - h, ratio_lam, exponent)
        - regularised_power(ratio_lam - 2 * h, ratio_lam, exponent)
    ) / h
    outer = exponent * ratio_lam ** (exponent - 1.0)
    assert inner == pytest.approx(outer, rel=1e-4)
    # the slope at zero is finite: (3 - a) / 2 r_lam^(a - 1)
    slope0 = regularised_power(1e-12, ratio_lam, exponent) / 1e-12
    assert slope0 == pytest.approx(0.5 * (3.0 - exponent) * ratio_lam ** (exponent - 1.0), rel=1e-9)
    # at the square root it is the orifice's regularisation (hil_plant.models.orifice), scaled
    if exponent == 0.5:
        from hil_plant.models.orifice import regularised_sqrt

        for dp in (3e3, -7e3, 2e5):
            assert np.sqrt(1e6) * regularised_power(dp / 1e6, 1e4 / 1e6, 0.5) == pytest.approx(
                regularised_sqrt(dp, 1e4), rel=1e-12
            )


# ------------------------------------------------------------------------------------------------
# leakage_change: the leak paths' exponent, in the composed plants


def _derivative(model: PlantModel, x: np.ndarray, u: np.ndarray, **changes: float) -> np.ndarray:
    params = dataclasses.replace(model.params_type(), **changes)
    return model.evaluate_derivative(x, u, params.to_array())


@pytest.mark.parametrize("exponent", [0.5, 0.75, 1.0])
def test_the_hst_motor_s_leak_paths_follow_their_exponent_matched_at_the_reference(exponent: float) -> None:
    # the port pressures' rates with a path on, less with it off, are that path's flow times Kpm
    model = hst_effects.attach(("leakage_change",)).model
    nominal = HstParams()
    x = np.zeros(model.n_states)
    x[[0, 2, 3, 4, 6]] = [6.0, 72e5, 31e5, 40.0, 12e5]
    u = np.asarray(model.input_defaults, dtype=float)
    law = {"gap_leak_flow_exponent": exponent}
    off = _derivative(model, x, u, gap_cross_leak_factor=0.0, gap_external_leak_factor=0.0, **law)
    cross = _derivative(model, x, u, gap_cross_leak_factor=4.0, gap_external_leak_factor=0.0, **law)
    external = _derivative(model, x, u, gap_cross_leak_factor=0.0, gap_external_leak_factor=4.0, **law)
    kpm, p_ref = nominal.Kpm_Nm5, 50e5
    # the oil's compliance near cavitation (hil_plant.models.fluid) scales each rate by about
    # 1 - (p_cav / p)^2, under 3e-4 at these pressures: hence rel 1e-3, where a = 1/2 and a = 1 differ
    # by 10-20 %
    q_cross = (off[2] - cross[2]) / kpm
    assert (cross[3] - off[3]) / kpm == pytest.approx(q_cross, rel=1e-3)  # it leaves A and enters B
    assert q_cross == pytest.approx(4.0 / nominal.Ripl_Nsm5 * p_ref * (41e5 / p_ref) ** exponent, rel=1e-3)
    assert (off[2] - external[2]) / kpm == pytest.approx(
        4.0 / nominal.Rlkg_Nsm5 * p_ref * (72e5 / p_ref) ** exponent, rel=1e-3
    )
    assert (off[3] - external[3]) / kpm == pytest.approx(
        4.0 / nominal.Rlkg_Nsm5 * p_ref * (31e5 / p_ref) ** exponent, rel=1e-3
    )


def test_the_cylinder_piston_s_leak_follows_its_exponent_and_doubles_for_four_times_the_drop() -> None:
    model = cylinder_effects.attach(("leakage_change",)).model
    nominal = CylinderParams()
    u = np.asarray(model.input_defaults, dtype=float)
    flows = []
    for p2 in (40e5, 25e5):  # drops of 5 and 20 bar across the piston
        x = np.zeros(model.n_states)
        x[[1, 3, 4, 5]] = [0.1, 45e5, p2, 57e5]
        changes: dict[str, Any] = {"gap_leak_flow_exponent": 0.5}
        off = _derivative(model, x, u, **changes)
        on = _derivative(model, x, u, gap_cross_leak_m3_s_Pa=2e-11, **changes)
        volume_1 = nominal.V01_m3 + nominal.A1_m2 * 0.1
        flows.append((off[3] - on[3]) * volume_1 / nominal.bulk_modulus_Pa)
    # (rel 1e-3: the oil's compliance near cavitation, as for the hst's paths)
    assert flows[1] == pytest.approx(2.0 * flows[0], rel=1e-3)  # turbulent: four times the drop, twice
    assert flows[1] == pytest.approx(2e-11 * 30e5 * np.sqrt(20e5 / 30e5), rel=1e-3)


# ------------------------------------------------------------------------------------------------
# supply_pressure_droop: the hst's supply line with its laminar part


def test_the_hst_supply_line_loses_r_l_q_plus_r_q_squared_of_the_flow_the_valve_draws() -> None:
    # steady at a constant current: the valve passes V1 = kf x sqrt(p_S,eff - Pmi), so the
    # pressure the P port sees is read back from the logged flow, and the line lost the rest
    model = hst_effects.attach(("supply_pressure_droop",)).model
    nominal = HstParams()
    n, laminar, loss = 600, 2e10, 3e13
    u = np.tile(np.asarray(model.input_defaults, dtype=float), (n, 1))
    u[:, 0] = 8.0
    names = model.output_names
    values = {"gap_supply_line_loss_Pa_s2_m6": loss, "gap_supply_line_laminar_Pa_s_m3": laminar}
    params = dataclasses.replace(model.params_type(), **values)
    out = _trajectory(model, params, u, HST.n_states, 2)[-1]
    q = out[names.index("flow_in_lpm")] / 6e4
    opening = out[names.index("spool_pos_mA")]
    p_port = out[names.index("p_motor_in_bar")] * 1e5 + (q / (opening * nominal.kf_m3_s_per_mA_sqrtPa)) ** 2
    assert nominal.Psupl_Pa - p_port == pytest.approx(laminar * q + loss * q * q, rel=1e-3)
    assert laminar * q > loss * q * q  # the laminar part shows on its own at this flow
    # the laminar part is a shape of the line: without the line it does nothing, bit for bit
    bare = _trajectory(model, model.params_type(), u, HST.n_states, 2)
    alone = dataclasses.replace(model.params_type(), **{"gap_supply_line_laminar_Pa_s_m3": laminar})
    np.testing.assert_array_equal(_trajectory(model, alone, u, HST.n_states, 2), bare)


# ------------------------------------------------------------------------------------------------
# load_valve_nonlinear: the throttle's exponent


def test_a_throttle_passes_its_drop_to_the_power_n_and_the_linear_law_s_flow_at_the_match() -> None:
    for exponent in (0.6, 0.8):
        q = throttle_flow(8e5, 5e9, 5e5, exponent, 1e4)
        assert throttle_flow(16e5, 5e9, 5e5, exponent, 1e4) == pytest.approx(2.0**exponent * q, rel=1e-12)
        assert throttle_flow(5e5, 5e9, 5e5, exponent, 1e4) == pytest.approx(5e5 / 5e9, rel=1e-12)
    # at n = 1/2 it is the orifice law's own code
    for dp in (8e5, 3e3, -2e5):
        assert throttle_flow(dp, 5e9, 5e5, 0.5, 1e4) == orifice_law_flow(dp, 5e9, 5e5, 1e4)


def test_the_hst_pump_pressure_follows_a_throttle_of_exponent_n() -> None:
    # the pump's flow Dp w passes the throttle: Ppp - Pbp = p_m (Dp w Rpl / p_m)^(1/n)
    model = hst_effects.attach(("load_valve_nonlinear",)).model
    nominal = HstParams()
    n, p_match, exponent = 1200, 3e5, 0.7
    u = np.tile(np.asarray(model.input_defaults, dtype=float), (n, 1))
    u[:, 0] = 8.0
    values = {
        "gap_load_orifice_fraction": 1.0,
        "gap_load_orifice_match_Pa": p_match,
        "gap_load_orifice_exponent": exponent,
    }
    out = _trajectory(model, dataclasses.replace(model.params_type(), **values), u, HST.n_states, 2)[-1]
    names = model.output_names
    dp = out[names.index("p_pump_bar")] * 1e5 - nominal.Pbp_Pa
    q_pump = nominal.Dp_m3_rad * out[names.index("speed_rad_s")]
    assert dp == pytest.approx(p_match * (q_pump * 5e9 / p_match) ** (1.0 / exponent), rel=0.01)


# ------------------------------------------------------------------------------------------------
# the shapes recovered by the diagnosis's own fit from short simulated runs


def _hst_run(values: dict[str, float], n: int, seed: int) -> MeasuredRun:
    plant = gap_plant("hst")
    model = plant.model
    rng = np.random.default_rng(seed)
    t = np.arange(n, dtype=np.float64) * DT
    u = np.tile(np.asarray(model.input_defaults, dtype=float), (n, 1))
    current = np.zeros(n)
    k = 0
    while k < n:
        hold = int(rng.uniform(0.15, 0.4) / DT)
        current[k : k + hold] = rng.uniform(2.0, 9.0)
        k += hold
    u[:, 0] = current
    u[:, 1] = np.where(t > 0.5 * t[-1], 2e10, 5e9)
    u[:, model.input_names.index("ref_time_s")] = t
    params = dataclasses.replace(model.params_type(), **values)
    x0 = steady_state(model, params, u[0])
    _, readings, done = Solver(model, params, DT, 2).run(x0, u)
    assert done == n
    readings_by_name = {name: readings[:n, i] for i, name in enumerate(model.output_names)}
    inputs = {"valve_current_mA": u[:, 0].copy(), "load_resistance_Nsm5": u[:, 1].copy()}
    return MeasuredRun("flow_laws", t, inputs, readings_by_name)


def _recovered(
    effect_id: str,
    values: dict[str, float],
    fitted: tuple[str, ...],
    start: dict[str, float],
    fixed: dict[str, float] | None = None,
) -> dict[str, float]:
    plant = gap_plant("hst")
    run = _hst_run(values, 2400, 5)
    signals = ["p_motor_in_bar", "p_motor_out_bar", "p_pump_bar", "speed_rad_s", "flow_in_lpm"]
    evaluator = Evaluator(plant, HstParams(), [run], signals)
    evaluator.set_reference({})
    windows = [Window(0, 300, 1300, 200), Window(0, 1300, 2400, 1200)]
    params = [p for p in plant.effects[effect_id].params if p.name in fitted]
    assert [p.name for p in params] == list(fitted)
    result = fit(evaluator, windows, params, start=start, fixed=fixed, max_nfev=30)
    assert result.cost < 0.01 * result.start_cost, result
    return result.values


def test_the_hst_supply_line_s_laminar_part_is_recovered_from_a_short_run() -> None:
    truth = {"gap_supply_line_loss_Pa_s2_m6": 3e13, "gap_supply_line_laminar_Pa_s_m3": 2e10}
    fitted = _recovered(
        "supply_pressure_droop",
        truth,
        ("gap_supply_line_loss_Pa_s2_m6", "gap_supply_line_laminar_Pa_s_m3"),
        {"gap_supply_line_loss_Pa_s2_m6": 1.5e14, "gap_supply_line_laminar_Pa_s_m3": 0.0},
    )
    assert fitted["gap_supply_line_laminar_Pa_s_m3"] == pytest.approx(2e10, rel=0.1)


def test_the_hst_leak_exponent_is_recovered_from_a_short_run() -> None:
    truth = {"gap_cross_leak_factor": 6.0, "gap_leak_flow_exponent": 0.6}
    fitted = _recovered(
        "leakage_change",
        truth,
        ("gap_cross_leak_factor", "gap_leak_flow_exponent"),
        {"gap_cross_leak_factor": 4.0, "gap_leak_flow_exponent": 1.0},
    )
    assert fitted["gap_leak_flow_exponent"] == pytest.approx(0.6, abs=0.05)
    assert fitted["gap_cross_leak_factor"] == pytest.approx(6.0, rel=0.1)


def test_the_hst_throttle_exponent_is_recovered_from_a_short_run() -> None:
    truth = {
        "gap_load_orifice_fraction": 1.0,
        "gap_load_orifice_match_Pa": 8e5,
        "gap_load_orifice_exponent": 0.7,
    }
    fitted = _recovered(
        "load_valve_nonlinear",
        truth,
        ("gap_load_orifice_match_Pa", "gap_load_orifice_exponent"),
        {"gap_load_orifice_match_Pa": 5e5, "gap_load_orifice_exponent": 0.5},
        fixed={"gap_load_orifice_fraction": 1.0},
    )
    assert fitted["gap_load_orifice_exponent"] == pytest.approx(0.7, abs=0.03)
