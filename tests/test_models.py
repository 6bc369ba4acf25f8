"""Plant model invariants: declared Jacobian sparsity, steady-state flow balance, physical bounds,
energy not created."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil_plant.models.base import ModelParams, PlantModel
from hil_plant.rigs.cylinder.equations import CYLINDER, CylinderParams
from hil_plant.rigs.hst.equations import HST, HstParams
from hil_plant.solver import steady_state

PLANTS: list[tuple[PlantModel, ModelParams]] = [
    (HST, HstParams()),
    (HST, HstParams(dead_band_enabled=True, load_valve_nonlinear=True)),
    (CYLINDER, CylinderParams()),
    (CYLINDER, CylinderParams(pid_enabled=True)),
]


@pytest.mark.parametrize(("model", "params"), PLANTS)
def test_declared_jacobian_pattern_covers_every_dependence(model: PlantModel, params: ModelParams) -> None:
    """Entries outside the declared sparsity must be zero at random states, else the grouped
    finite differences of the solver would mix columns."""
    rng = np.random.default_rng(7)
    p = params.to_array()
    scales = np.asarray(model.state_scales)
    declared = np.zeros((model.n_states, model.n_states), dtype=bool)
    for column, rows in enumerate(model.jacobian_rows):
        declared[list(rows), column] = True
    for _ in range(200):
        x = model.initial_guess(params, model.input_vector()) + rng.normal(size=model.n_states) * scales * 3
        u = model.input_vector()
        u[0] = rng.uniform(*model.input_limits[0]) * 0.01
        f0 = model.evaluate_derivative(x, u, p)
        for j in range(model.n_states):
            xj = x.copy()
            xj[j] += 1e-4 * max(abs(x[j]), scales[j])
            changed = model.evaluate_derivative(xj, u, p) != f0
            undeclared = changed & ~declared[:, j]
            assert not undeclared.any(), (
                f"f{np.flatnonzero(undeclared)} depends on state {model.state_names[j]}"
            )


def _hst_steady(current_mA: float, rpl: float, params: HstParams | None = None) -> dict[str, float]:
    params = params or HstParams()
    u = np.array([current_mA, rpl])
    x = steady_state(HST, params, u)
    y = HST.evaluate_outputs(x, u, params.to_array())
    out = dict(zip(HST.output_names, y, strict=True))
    assert np.allclose(HST.evaluate_derivative(x, u, params.to_array())[[0, 1, 2, 3, 4, 6]], 0.0, atol=1e-3)
    return out


@pytest.mark.parametrize(("current_mA", "rpl"), [(3.0, 5e9), (8.0, 5e9), (8.0, 6e10), (5.0, 1e11)])
def test_hst_steady_state_flow_balance(current_mA: float, rpl: float) -> None:
    """Eqs. 3.9-3.10: V1 = Dm w + Vilkg + Vlkg1 and V2 = Dm w + Vilkg - Vlkg2 at steady state."""
    params = HstParams()
    y = _hst_steady(current_mA, rpl, params)
    p_in, p_out = y["p_motor_in_bar"] * 1e5, y["p_motor_out_bar"] * 1e5
    w = y["speed_rad_s"]
    cross = (p_in - p_out) / params.Ripl_Nsm5
    v1 = params.Dm_m3_rad * w + cross + p_in / params.Rlkg_Nsm5
    v2 = params.Dm_m3_rad * w + cross - p_out / params.Rlkg_Nsm5
    assert y["flow_in_lpm"] == pytest.approx(v1 * 6e4, rel=1e-6)
    assert y["flow_out_lpm"] == pytest.approx(v2 * 6e4, rel=1e-6)
    # eq. 3.16-3.17: the pump's whole flow passes the loading valve, Ppp - Pbp = Rpl Dp w
    assert y["p_pump_bar"] * 1e5 - params.Pbp_Pa == pytest.approx(rpl * params.Dp_m3_rad * w, rel=1e-6)


@pytest.mark.parametrize(("current_mA", "rpl"), [(3.0, 5e9), (8.0, 5e9), (8.0, 6e10)])
def test_hst_energy_not_created(current_mA: float, rpl: float) -> None:
    """Mechanical power out of the shaft never exceeds the hydraulic power the valve draws."""
    params = HstParams()
    y = _hst_steady(current_mA, rpl, params)
    hydraulic_in_W = params.Psupl_Pa * y["flow_in_lpm"] / 6e4
    shaft_out_W = y["torque_load_Nm"] * y["speed_rad_s"]
    assert 0.0 < shaft_out_W < hydraulic_in_W


def test_hst_speed_rises_with_current_and_falls_with_load() -> None:
    speeds = [_hst_steady(i, 5e9)["speed_rad_s"] for i in (2.0, 4.0, 6.0, 8.0)]
    assert np.all(np.diff(speeds) > 0)
    loaded = [_hst_steady(8.0, r)["speed_rad_s"] for r in (5e9, 2e10, 6e10, 2e11)]
    assert np.all(np.diff(loaded) < 0)


@settings(max_examples=40, deadline=None)
@given(
    current=st.floats(-15.0, 15.0),
    log_rpl=st.floats(9.0, 12.0),
    kpm_exp=st.floats(12.0, 15.0),
)
def test_hst_pressures_stay_physical(current: float, log_rpl: float, kpm_exp: float) -> None:
    from hil_plant.solver import Solver

    params = HstParams(Kpm_Nm5=10**kpm_exp, Kpp_Nm5=10**kpm_exp)
    inputs = np.tile([current, 10**log_rpl], (300, 1))
    inputs[150:, 0] = -current
    x0 = HST.initial_guess(params, inputs[0])
    _, readings, done = Solver(HST, params, 1e-3, 4).run(x0, inputs)
    assert done == len(inputs)
    pressures_bar = readings[:, 1:4]
    assert np.all(np.isfinite(readings))
    assert pressures_bar.min() >= -1.0
    # energy: a reversal can compress the oil with at most the shaft's kinetic energy (no cross-port
    # relief valves in the paper's circuit), p <= Psupl + sqrt(2 K E_kin)
    kinetic_J = 0.5 * params.J_kgm2 * np.max(np.abs(readings[:, 4])) ** 2
    bound_bar = (params.Psupl_Pa + np.sqrt(2.0 * params.Kpm_Nm5 * kinetic_J)) / 1e5
    assert pressures_bar.max() <= 1.5 * bound_bar + 1.0


def test_cylinder_supply_balance_at_rest() -> None:
    """Valve closed, piston held: all the pump's flow leaves by the relief valve and null leakage."""
    params = CylinderParams(valve_null_leak_m3_s_Pa=0.0)
    u = np.array([0.0, 10.0, 0.0, 100.0])
    x = steady_state(CYLINDER, params, u)
    y = dict(zip(CYLINDER.output_names, CYLINDER.evaluate_outputs(x, u, params.to_array()), strict=True))
    # relief carries QS: p_supply within the valve's override band of 57..60 bar
    assert 57.0 < y["p_supply_bar"] <= 60.5


def test_cylinder_piston_speed_bounded_by_pump_flow() -> None:
    from hil_plant.solver import simulate

    params = CylinderParams(initial_position_m=0.0)
    inputs = np.tile([100.0, 1.0, 0.0, 100.0], (400, 1))
    result = simulate(CYLINDER, params, inputs)
    # after the first 0.1 s (the supply line's compressed oil gives a short faster start)
    v_steady = result.column("velocity_mm_s")[100:400]
    qs_over_a1_mm_s = params.pump_flow_m3_s / params.A1_m2 * 1e3
    assert v_steady.mean() <= qs_over_a1_mm_s * 1.01
    assert v_steady.mean() > 0.8 * qs_over_a1_mm_s


def test_cylinder_end_stops_hold() -> None:
    from hil_plant.solver import simulate

    params = CylinderParams()
    inputs = np.tile([60.0, 50.0, 0.0, 100.0], (1500, 1))
    inputs[700:, 0] = -60.0
    result = simulate(CYLINDER, params, inputs)
    position = result.column("position_mm")
    assert result.frames_done == len(inputs)
    assert position.max() < 200.0 + 1.0
    assert position.min() > -1.0
    assert np.all(np.isfinite(result.readings))


@pytest.mark.parametrize("model", [HST, CYLINDER])
def test_parameter_bounds_reject_nonsense(model: PlantModel) -> None:
    import dataclasses

    base = model.params_type()
    first_float = next(n for n in base.field_names() if not isinstance(getattr(base, n), bool))
    bad = dataclasses.replace(base, **{first_float: -1.0})
    assert any(name == first_float for name, _ in bad.problems())
    assert not base.problems()
