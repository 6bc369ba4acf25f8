"""Effects composed onto a rig's equations (hil_plant.models.compose): at their null values they give
the bare rig's trajectory bit for bit, each parameter is declared once with sound bounds, and a
composition that cannot be built says why."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil_plant.models.base import ModelParams, PlantModel
from hil_plant.models.compose import compose
from hil_plant.rigs.hst import effects as hst_effects
from hil_plant.rigs.hst.equations import HST, TEMPLATE, HstParams
from hil_plant.solver.simulate import Solver, steady_state

DT = 1.0e-3


def _inputs(model: PlantModel, n: int) -> np.ndarray:
    """Current steps through zero, a sine, a load step and a reversal: every site is exercised."""
    t = np.arange(n) * DT
    u = np.tile(np.asarray(model.input_defaults, dtype=np.float64), (n, 1))
    u[:, 0] = 3.0 + 5.0 * (t > 0.2) - 10.0 * (t > 0.7) + 2.0 * np.sin(2 * np.pi * 4 * t) * (t > 1.0)
    u[:, 1] = 5e9 * (1.0 + 2.0 * (t > 0.5))
    if "ref_time_s" in model.input_names:
        u[:, model.input_names.index("ref_time_s")] = t
    return u


def _readings(model: PlantModel, params: ModelParams, n: int = 1500) -> np.ndarray:
    u = _inputs(model, n)
    x0 = steady_state(model, params, u[0], frame_s=DT, substeps=2)
    states, readings, done = Solver(model, params, DT, 2).run(x0, u)
    assert done == n
    return np.hstack([readings, states[:, : HST.n_states]])


@pytest.fixture(scope="module")
def bare() -> np.ndarray:
    return _readings(HST, HstParams(dead_band_enabled=True, load_valve_nonlinear=True))


def test_every_effect_at_its_null_value_gives_the_bare_rig_bit_for_bit(bare: np.ndarray) -> None:
    composed = hst_effects.library()
    model = composed.model
    params = model.params_type(**vars(HstParams(dead_band_enabled=True, load_valve_nonlinear=True)))
    assert model.state_names[: HST.n_states] == HST.state_names  # the rig's states never move
    np.testing.assert_array_equal(_readings(model, params), bare)


@pytest.mark.parametrize("effect_id", ["valve_dead_band", "line_dynamics", "supply_pressure_droop"])
def test_one_effect_attached_at_its_null_value_is_the_bare_rig(bare: np.ndarray, effect_id: str) -> None:
    composed = hst_effects.attach((effect_id,))
    model = composed.model
    params = model.params_type(**vars(HstParams(dead_band_enabled=True, load_valve_nonlinear=True)))
    np.testing.assert_array_equal(_readings(model, params), bare)


def test_an_effect_away_from_null_changes_the_trajectory(bare: np.ndarray) -> None:
    model = hst_effects.attach(("valve_dead_band",)).model
    values = {**vars(HstParams(dead_band_enabled=True, load_valve_nonlinear=True)), "gap_dead_band_mA": 1.0}
    params = model.params_type(**values)
    moved = _readings(model, params)
    speed = HST.output_names.index("speed_rad_s")
    assert np.max(np.abs(moved[:, speed] - bare[:, speed])) > 1.0


def test_each_effect_parameter_is_declared_once_with_sound_bounds() -> None:
    seen: set[str] = set()
    for attachment in hst_effects.ATTACHMENTS:
        for param in attachment.params:
            assert param.name not in seen and param.name not in HstParams.field_names()
            seen.add(param.name)
            assert param.low <= param.null <= param.high, param.name
            low = param.low if param.fit_low is None else param.fit_low
            high = param.high if param.fit_high is None else param.fit_high
            assert param.low <= low < high <= param.high, param.name
            for probe in param.probes:
                assert low <= probe <= high, param.name
    params_type = hst_effects.library().model.params_type
    assert params_type().problems() == []
    for name in seen:
        assert name in params_type.BOUNDS or isinstance(getattr(params_type(), name), bool)


def test_two_effects_on_one_site_and_an_unknown_site_are_refused() -> None:
    dead_band = next(a for a in hst_effects.ATTACHMENTS if a.effect_id == "valve_dead_band")
    twin = type(dead_band)(effect_id="valve_lap", forms=dict(dead_band.forms), params=())
    with pytest.raises(ValueError, match="site 'valve_opening' of rig hst takes one effect"):
        compose(TEMPLATE, (dead_band, twin))
    stray = type(dead_band)(effect_id="stray", forms={"valve_orifice": dead_band.forms["valve_opening"]})
    with pytest.raises(ValueError, match="effect stray: rig hst has no site 'valve_orifice'"):
        compose(TEMPLATE, (stray,))


def test_effect_states_come_after_the_rig_states_with_their_scales() -> None:
    model = hst_effects.library().model
    added = model.state_names[HST.n_states :]
    assert added == (
        "load_z",
        "time_s",
        "p_valve_a_Pa",
        "q_line_a_m3_s",
        "p_valve_b_Pa",
        "q_line_b_m3_s",
        "bristle_torque_Nm",
        "supply_sag_Pa",
    )
    assert model.input_names[: HST.n_inputs] == HST.input_names
    assert model.state_lower_bounds[HST.n_states] == -1.0 and math.isinf(model.state_lower_bounds[-1])


def test_the_cylinder_library_at_null_values_is_the_bare_cylinder_bit_for_bit() -> None:
    from hil_plant.rigs.cylinder.effects import library as cylinder_library
    from hil_plant.rigs.cylinder.equations import CYLINDER, CylinderParams

    n = 1500
    t = np.arange(n) * DT
    model = cylinder_library().model
    runs = []
    for m in (CYLINDER, model):
        u = np.tile(np.asarray(m.input_defaults, dtype=np.float64), (n, 1))
        u[:, 0] = 30.0 * np.sign(np.sin(2 * np.pi * 1.5 * t)) + 10.0 * np.sin(2 * np.pi * 7.0 * t)
        u[:, 1] = 10.0 + 20.0 * (t > 0.8)
        u[:, 2] = 200.0 * (t > 1.1)
        params = m.params_type(**vars(CylinderParams(pid_enabled=False)))
        x0 = steady_state(m, params, u[0], frame_s=DT, substeps=3)
        states, readings, done = Solver(m, params, DT, 3).run(x0, u)
        assert done == n
        runs.append(np.hstack([readings, states[:, : CYLINDER.n_states]]))
    np.testing.assert_array_equal(runs[1], runs[0])


def test_the_press_library_at_null_values_is_the_bare_press_bit_for_bit() -> None:
    from hil_plant.rigs.mts_press.effects import library as press_library
    from hil_plant.rigs.mts_press.equations import MTS_PRESS, PressParams

    n = 1500
    t = np.arange(n) * DT
    model = press_library().model
    assert model.state_names[: MTS_PRESS.n_states] == MTS_PRESS.state_names
    runs = []
    for m in (MTS_PRESS, model):
        # a displacement chirp through zero and a step: the load moves both ways and at rest
        u = (5.0 * np.sin(2 * np.pi * (0.5 + 3.0 * t) * t) + 2.0 * (t > 1.2))[:, None]
        params = m.params_type(**vars(PressParams()))
        x0 = steady_state(m, params, u[0], frame_s=DT, substeps=1)
        states, readings, done = Solver(m, params, DT, 1).run(x0, u)
        assert done == n
        runs.append(np.hstack([readings, states[:, : MTS_PRESS.n_states]]))
    np.testing.assert_array_equal(runs[1], runs[0])
    assert np.ptp(runs[0][:, 1]) > 100.0  # the force moved: the comparison is not of two rests


def test_a_slew_limited_spool_moves_at_its_top_speed_on_a_large_step_only() -> None:
    # valve_dynamics' second family on the cylinder: a pilot stage that bounds the spool's speed.
    # A 50 % step at 1 / 0.2 s takes 100 ms; the 2.3 ms lag alone takes about 10 ms. A 1 % step
    # asks for 4 per second at most, below the bound, and moves as the lag moves it.
    from hil_plant.gap.data import MeasuredRun
    from hil_plant.gap.evaluate import Evaluator
    from hil_plant.gap.plants import gap_plant
    from hil_plant.rigs.cylinder.equations import CylinderParams

    n = 300
    readings = ["spool_pos_pct", "p_a_bar", "p_b_bar", "p_supply_bar", "velocity_mm_s"]
    spool = {}
    for step_pct in (50.0, 1.0):
        command = np.where(np.arange(n) >= 50, step_pct, 0.0)
        inputs = {
            "valve_cmd_pct": command,
            "load_mass_kg": np.full(n, 10.0),
            "load_force_N": np.zeros(n),
            "position_setpoint_mm": np.full(n, 100.0),
        }
        logged = {name: np.zeros(n) for name in [*readings, "position_mm"]}
        logged["position_mm"][:] = 100.0
        logged["p_supply_bar"][:] = 57.0
        run = MeasuredRun("step", np.arange(n, dtype=np.float64) * 1e-3, inputs, logged)
        evaluator = Evaluator(gap_plant("cylinder"), CylinderParams(), [run], readings)
        for slew_s in (0.0, 0.2):
            spool[step_pct, slew_s] = evaluator.run_readings(0, {"gap_spool_slew_s": slew_s})["spool_pos_pct"]
    limited = spool[50.0, 0.2]
    # 0.5 % per millisecond from the step on, up to the command
    assert limited[100] == pytest.approx(25.0, abs=0.3)
    assert np.max(np.diff(limited)) == pytest.approx(0.5, rel=0.02)
    assert limited[160] == pytest.approx(50.0, abs=0.1)
    assert spool[50.0, 0.0][70] == pytest.approx(50.0, abs=0.1)  # the lag alone: there in 20 ms
    np.testing.assert_array_equal(spool[1.0, 0.2], spool[1.0, 0.0])
