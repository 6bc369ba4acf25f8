"""The effect library's forward models: null values give the nominal plant exactly, each effect at a
physical magnitude changes the readings the way its physics says, and the compiled models' declared
Jacobian sparsity covers their real dependencies."""

from __future__ import annotations

import dataclasses
import itertools
from typing import Any

import numpy as np
import pytest

from hil_plant.effects.bulk_modulus import air_stiffness_factor
from hil_plant.effects.drive_current_noise import current_ripple
from hil_plant.effects.friction_stiction import stribeck_excess
from hil_plant.effects.load_friction import bouc_wen_rate
from hil_plant.effects.load_valve_nonlinear import orifice_law_flow, poppet_opening
from hil_plant.effects.piston_ripple import displacement_ripple
from hil_plant.effects.sensor_delay import delayed
from hil_plant.effects.supply_pressure_droop import (
    accumulator_sag_rate,
    laminar_line_loss_supply_pressure,
    line_loss_supply_pressure,
)
from hil_plant.gap.effects import EFFECT_IDS
from hil_plant.gap.plants import gap_plant
from hil_plant.models.base import ModelParams, PlantModel
from hil_plant.rigs.cylinder.effects import library as cylinder_library
from hil_plant.rigs.hst.effects import library
from hil_plant.rigs.hst.equations import HST, HstParams
from hil_plant.rigs.mts_press.effects import library as press_library
from hil_plant.solver.simulate import Solver, steady_state

DT = 1.0e-3
# the hst rig with every effect of its library attached (hil_plant.rigs.hst.effects)
HST_GAP = library().model
CYLINDER_GAP = cylinder_library().model
PRESS_GAP = press_library().model


def HstGapParams(**changes: Any) -> ModelParams:
    """The library model's parameters: the effects at their null values, with ``changes``."""
    return dataclasses.replace(HST_GAP.params_type(), **changes)


def _run(model: PlantModel, params: ModelParams, inputs: np.ndarray) -> np.ndarray:
    x0 = steady_state(model, params, inputs[0])
    _, readings, done = Solver(model, params, DT, 2).run(x0, inputs)
    assert done == inputs.shape[0]
    return readings[:-1]


def _hst_inputs(current: np.ndarray, rpl: float = 5e9) -> np.ndarray:
    n = current.size
    u = np.zeros((n, 5))
    u[:, 0] = current
    u[:, 1] = rpl
    u[:, 4] = np.arange(n) * DT
    return u


STEP = np.concatenate([np.full(300, 3.0), np.full(900, 8.0)])
SPEED = HST.output_names.index("speed_rad_s")
PMI = HST.output_names.index("p_motor_in_bar")
PPUMP = HST.output_names.index("p_pump_bar")


@pytest.fixture(scope="module")
def nominal_hst() -> np.ndarray:
    return _run(HST_GAP, HstGapParams(), _hst_inputs(STEP))


def test_every_library_id_is_documented() -> None:
    from hil_plant.gap.effects import DESCRIPTIONS

    assert set(DESCRIPTIONS) == set(EFFECT_IDS)
    assert all(len(DESCRIPTIONS[effect_id]) > 20 for effect_id in EFFECT_IDS)
    # hil_plant's own: thirteen suspects and one rig element (the hst's cross-port reliefs)
    from hil_plant.effects import get_effect, shipped_ids

    assert len(shipped_ids()) == 14
    assert [e for e in shipped_ids() if not get_effect(e).suspect] == ["cross_port_relief"]


def test_null_effects_give_the_nominal_hst_exactly(nominal_hst: np.ndarray) -> None:
    reference = _run(HST, HstParams(), _hst_inputs(STEP)[:, :2])
    np.testing.assert_allclose(nominal_hst, reference, rtol=0, atol=1e-9)


def _with(**changes: float) -> np.ndarray:
    params = HstGapParams(**changes)
    return _run(HST_GAP, params, _hst_inputs(STEP))


def test_dead_band_slows_and_lowers_the_speed(nominal_hst: np.ndarray) -> None:
    out = _with(gap_dead_band_mA=1.0)
    # the open area lost to the lap: speed at 8 mA drops by about 1/8 of the nominal
    assert out[-1, SPEED] < 0.92 * nominal_hst[-1, SPEED]
    assert out[-1, SPEED] > 0.80 * nominal_hst[-1, SPEED]


def test_stiction_acts_only_at_low_speed(nominal_hst: np.ndarray) -> None:
    high = _with(gap_stiction_excess_Nm=3.0, gap_stribeck_speed_rad_s=2.0)
    assert abs(high[-1, SPEED] - nominal_hst[-1, SPEED]) < 0.01
    slow_inputs = _hst_inputs(np.full(1000, 0.4))
    base = _run(HST_GAP, HstGapParams(), slow_inputs)
    sticky = _run(HST_GAP, HstGapParams(gap_stiction_excess_Nm=3.0), slow_inputs)
    assert abs(sticky[-1, SPEED]) < abs(base[-1, SPEED])


def test_cracking_loading_valve_holds_the_pump_pressure_up(nominal_hst: np.ndarray) -> None:
    out = _with(gap_load_crack_Pa=6e5)
    assert out[-1, PPUMP] == pytest.approx(nominal_hst[-1, PPUMP] + 6.0, abs=1.0)


def test_poppet_loading_valve_opens_with_the_pressure(nominal_hst: np.ndarray) -> None:
    # the form: shut at 0, lift proportional to the pressure (flow ~ dp^2), fully open far above p_f
    assert poppet_opening(0.0, 1e6, 3.0) == 0.0
    assert poppet_opening(1e4, 1e6, 3.0) == pytest.approx(1e-2, rel=1e-5)
    assert poppet_opening(1e8, 1e6, 3.0) == pytest.approx(1.0, abs=1e-5)
    assert poppet_opening(1e6, 1e6, 3.0) == pytest.approx(2.0 ** (-1.0 / 3.0))
    assert poppet_opening(5e5, 0.0, 3.0) == 1.0
    lifts = [poppet_opening(dp, 1e6, 2.0) for dp in np.linspace(0.0, 5e6, 50)]
    assert all(b > a for a, b in itertools.pairwise(lifts))
    # in the plant: a partly open valve passes the pump's flow only at a higher pressure, and at
    # steady state the pump's flow Dp w is what the valve passes at that pressure
    p_full = 40e5
    out = _with(gap_load_full_open_Pa=p_full, gap_load_stop_sharpness=2.0)
    assert out[-1, PPUMP] > nominal_hst[-1, PPUMP] + 1.0
    params = HstParams()  # the rig's own parameters, which the library keeps
    dp_Pa = out[-1, PPUMP] * 1e5 - params.Pbp_Pa
    passed = dp_Pa / 5e9 * poppet_opening(dp_Pa, p_full, 2.0)
    assert passed == pytest.approx(params.Dp_m3_rad * out[-1, SPEED], rel=0.01)


def test_orifice_loading_valve_passes_the_square_root_of_its_drop(nominal_hst: np.ndarray) -> None:
    # the form: doubling the drop multiplies the flow by sqrt 2; at the match drop it passes what
    # the linear law passes; reverse flow is the mirror image
    q = orifice_law_flow(8e5, 5e9, 5e5, 1e4)
    assert orifice_law_flow(16e5, 5e9, 5e5, 1e4) == pytest.approx(np.sqrt(2.0) * q, rel=1e-12)
    assert orifice_law_flow(5e5, 5e9, 5e5, 1e4) == pytest.approx(5e5 / 5e9, rel=1e-12)
    assert orifice_law_flow(-8e5, 5e9, 5e5, 1e4) == -q
    # in the plant: the pump's flow Dp w passes the throttle at its square-root drop, so the pump
    # pressure above boost is (Dp w Rpl)^2 / p_m, not Dp w Rpl
    p_match = 3e5
    out = _with(gap_load_orifice_fraction=1.0, gap_load_orifice_match_Pa=p_match)
    params = HstParams()
    dp_Pa = out[-1, PPUMP] * 1e5 - params.Pbp_Pa
    q_pump = params.Dp_m3_rad * out[-1, SPEED]
    assert dp_Pa == pytest.approx((q_pump * 5e9) ** 2 / p_match, rel=0.01)
    assert dp_Pa > 1.2 * (nominal_hst[-1, PPUMP] * 1e5 - params.Pbp_Pa)
    # half the orifice law: between the two
    half = _with(gap_load_orifice_fraction=0.5, gap_load_orifice_match_Pa=p_match)
    assert nominal_hst[-1, PPUMP] < half[-1, PPUMP] < out[-1, PPUMP]


def test_piston_ripple_is_a_line_at_the_piston_order() -> None:
    n = 2000
    out = _run(HST_GAP, HstGapParams(gap_ripple_cos=0.02), _hst_inputs(np.full(n, 5.0)))
    speed = out[500:, SPEED]
    pressure = out[500:, PMI] - out[500:, PMI].mean()
    spectrum = np.abs(np.fft.rfft(pressure))
    freq = np.fft.rfftfreq(pressure.size, DT)
    expected = 18.0 * speed.mean() / (2 * np.pi)  # 9 pistons: 18 periods per revolution
    assert abs(freq[np.argmax(spectrum[1:]) + 1] - expected) < 2.0


def test_air_in_oil_softens_the_pressure_rise(nominal_hst: np.ndarray) -> None:
    out = _with(gap_air_fraction=3e-3)
    rise = slice(300, 330)
    assert np.max(np.abs(np.diff(out[rise, PMI]))) < np.max(np.abs(np.diff(nominal_hst[rise, PMI])))
    assert out[-1, SPEED] == pytest.approx(nominal_hst[-1, SPEED], rel=0.01)
    assert air_stiffness_factor(100e5, 1e-3, 1.5e9) == pytest.approx(1 / (1 + 1.5e9 * 1e-3 * 1e5 / 101e5**2))
    assert air_stiffness_factor(100e5, 0.0, 1.5e9) == 1.0


def test_polytropic_air_follows_its_gas_law() -> None:
    # the air (p V^n constant) has the stiffness n p_abs at its volume x_air (p_atm / p_abs)^(1/n):
    # at atmospheric pressure n times as stiff as isothermal air, and its compliance falls as
    # p_abs^-(1 + 1/n) instead of p_abs^-2 (it shrinks less as it is compressed)
    def compliance(p_gauge: float, exponent: float) -> float:
        return (1.0 / air_stiffness_factor(p_gauge, 3e-3, 1.5e9, exponent) - 1.0) / 1.5e9

    for p_gauge in (0.0, 10e5, 100e5):
        p_abs = p_gauge + 1e5
        air = 3e-3 * (1e5 / p_abs) ** (1 / 1.4)  # the air's volume at p
        assert compliance(p_gauge, 1.4) == pytest.approx(air / (1.4 * p_abs), rel=1e-9)
        assert compliance(p_gauge, 1.0 + 1e-9) == pytest.approx(compliance(p_gauge, 1.0), rel=1e-6)
    assert compliance(0.0, 1.4) == pytest.approx(compliance(0.0, 1.0) / 1.4, rel=1e-9)
    assert compliance(3e5, 1.4) / compliance(0.0, 1.4) == pytest.approx(4.0 ** -(1 + 1 / 1.4), rel=1e-9)
    assert compliance(3e5, 1.0) / compliance(0.0, 1.0) == pytest.approx(4.0**-2, rel=1e-9)
    # in the plant the two laws give different pressure transients from the same free air
    iso_run = _with(gap_air_fraction=3e-3)
    poly_run = _with(gap_air_fraction=3e-3, gap_air_polytropic_exponent=1.4)
    assert np.max(np.abs(poly_run[300:400, PMI] - iso_run[300:400, PMI])) > 0.1


def test_line_inertia_rings_after_a_step(nominal_hst: np.ndarray) -> None:
    out = _with(gap_line_inertance_kg_m4=3e8)

    def swings(p: np.ndarray) -> int:
        slope = np.diff(p)
        return int(np.count_nonzero(np.diff(np.sign(slope[np.abs(slope) > 0.2])) != 0))

    # the oil column in the line oscillates against the port volumes after the valve step
    assert swings(out[300:360, PMI]) >= swings(nominal_hst[300:360, PMI]) + 2


def test_slower_valve_delays_the_spool() -> None:
    base = _with()
    slow = _with(gap_spool_wn_ratio=0.3)
    spool = HST.output_names.index("spool_pos_mA")
    assert slow[305, spool] < base[305, spool]
    assert slow[-1, spool] == pytest.approx(base[-1, spool], abs=1e-3)


def test_supply_droop_and_leakage_cost_speed(nominal_hst: np.ndarray) -> None:
    assert _with(gap_supply_droop_Pa_s_m3=4e10)[-1, SPEED] < 0.97 * nominal_hst[-1, SPEED]
    assert _with(gap_cross_leak_factor=5.0)[-1, SPEED] < 0.98 * nominal_hst[-1, SPEED]


def test_supply_line_loss_grows_with_the_square_of_the_flow(nominal_hst: np.ndarray) -> None:
    # the form: the loss is R q|q| of the flow the edge then passes, in either direction
    gain, loss = 8 * 1.04e-8, 1.5e14
    for p_port in (40e5, 130e5):
        p_eff = line_loss_supply_pressure(gain, 100e5, p_port, loss)
        q = gain * np.sign(p_eff - p_port) * np.sqrt(abs(p_eff - p_port))
        assert 100e5 - p_eff == pytest.approx(loss * q * abs(q), rel=1e-12)
    assert line_loss_supply_pressure(gain, 100e5, 40e5, 0.0) == 100e5
    out = _with(gap_supply_line_loss_Pa_s2_m6=1.5e14)
    assert out[-1, SPEED] < 0.9 * nominal_hst[-1, SPEED]


def test_accumulator_sags_while_drawn_and_recovers_at_the_pump_flow() -> None:
    # the form: with the valve shut the sag falls at k(p) q_pump (the gas law's stiffness at the
    # pressure reached); within the compensator's band it settles where the pump gives what is drawn
    k_set, q_pump, band = 1.5e10, 6e-5, 0.2e5
    k_at = k_set * ((100e5 - 3e5 + 1e5) / 101e5) ** (1.0 + 1.0 / 1.4)
    assert accumulator_sag_rate(3e5, 0.0, 100e5, k_set, q_pump, 1.4, band) == pytest.approx(-k_at * q_pump)
    assert accumulator_sag_rate(0.25 * band, 0.25 * q_pump, 100e5, k_set, q_pump, 1.4, band) == 0.0
    # in the plant: a valve drawing more than the pump gives drains the accumulator, then shut
    current = np.concatenate([np.full(300, 3.0), np.full(900, 8.0), np.full(800, 0.0)])
    params = HstGapParams(gap_supply_accumulator_Pa_m3=k_set, gap_supply_pump_flow_m3_s=q_pump)
    u = _hst_inputs(current)
    states, readings, _ = Solver(HST_GAP, params, DT, 2).run(steady_state(HST_GAP, params, u[0]), u)
    sag = states[:, HST_GAP.state_names.index("supply_sag_Pa")]
    assert sag[1199] > sag[299] + 5e5  # drained at 8 mA
    nominal = _run(HST_GAP, HstGapParams(), u)
    assert readings[1199, SPEED] < 0.95 * nominal[1199, SPEED]
    for k in (1400, 1700):
        rate = (sag[k + 1] - sag[k - 1]) / (2 * DT)
        k_here = k_set * ((100e5 - sag[k] + 1e5) / 101e5) ** (1.0 + 1.0 / 1.4)
        assert rate == pytest.approx(-k_here * q_pump, rel=0.01)
    assert sag[-1] < sag[1199] - 5e5
    # a fit window's start: the accumulator settled where the valve draws just the pump's flow
    x = states[1199].copy()
    x[HST_GAP.state_names.index("supply_sag_Pa")] = 0.0
    p = params.to_array()
    library().prepare_state(x, p)
    settled = HST_GAP.evaluate_derivative(x, u[1199], p)[HST_GAP.state_names.index("supply_sag_Pa")]
    assert abs(settled) < 1e-6 * k_set * q_pump
    assert x[HST_GAP.state_names.index("supply_sag_Pa")] > 5e5


def test_drive_current_ripple_is_a_line_at_its_frequency() -> None:
    n = 2000
    params = HstGapParams(gap_current_sin_mA=0.3, gap_current_freq_Hz=50.0)
    out = _run(HST_GAP, params, _hst_inputs(np.full(n, 5.0)))
    spool = out[500:, 0] - out[500:, 0].mean()
    freq = np.fft.rfftfreq(spool.size, DT)
    assert freq[np.argmax(np.abs(np.fft.rfft(spool)))] == pytest.approx(50.0, abs=1.0)
    assert current_ripple(0.005, 1.0, 0.0, 50.0) == pytest.approx(1.0)


def test_load_friction_takes_its_yield_torque(nominal_hst: np.ndarray) -> None:
    out = _with(gap_load_yield_Nm=2.0)
    # steady sliding: z = 1, the yield torque adds to the Coulomb torque and slows the shaft
    assert out[-1, SPEED] < nominal_hst[-1, SPEED] - 0.5


def test_bouc_wen_stays_bounded_and_reduces_to_coulomb() -> None:
    z = 0.0
    for _ in range(20000):
        z += 1e-4 * bouc_wen_rate(z, 0.01, 1e-4, 2.0, 0.5)
    assert z == pytest.approx(1.0, abs=1e-3)
    assert bouc_wen_rate(0.5, -0.01, 1e-4, 2.0, 0.5) < 0.0
    assert bouc_wen_rate(0.3, 1.0, 0.0, 1.0, 0.5) == 0.0


def test_stribeck_and_ripple_forms() -> None:
    assert stribeck_excess(0.0, 2.0, 1.0, 0.05) == 0.0
    assert stribeck_excess(0.2, 2.0, 1.0, 0.05) == pytest.approx(2.0 * np.exp(-0.04) * np.tanh(4.0))
    assert stribeck_excess(10.0, 2.0, 1.0, 0.05) < 1e-30
    assert displacement_ripple(0.0, 18.0, 0.02, 0.0) == pytest.approx(1.02)


def test_sensor_delay_shifts_by_samples() -> None:
    signal = np.arange(10.0)
    np.testing.assert_allclose(delayed(signal, 2e-3, 1e-3)[2:], signal[:-2])
    np.testing.assert_allclose(delayed(signal, 0.5e-3, 1e-3)[1:], signal[1:] - 0.5)


def test_press_load_friction_is_a_hysteresis_loop() -> None:
    n = 2000
    t = np.arange(n) * DT
    u = (np.sin(2 * np.pi * 2.0 * t))[:, None]
    changes = {"gap_load_yield_N": 800.0, "gap_load_yield_travel_m": 1e-4}
    params = dataclasses.replace(PRESS_GAP.params_type(), **changes)
    out = _run(PRESS_GAP, params, u)
    base = _run(PRESS_GAP, PRESS_GAP.params_type(), u)
    extra = out[1000:, 1] - base[1000:, 1]
    assert np.max(extra) == pytest.approx(800.0, rel=0.05)
    assert np.min(extra) == pytest.approx(-800.0, rel=0.05)
    # the friction slows the loop only through the velocity stiffness: the displacement moves little
    assert np.max(np.abs(out[:, 0] - base[:, 0])) < 0.02


@pytest.mark.parametrize("model", [HST_GAP, CYLINDER_GAP, PRESS_GAP], ids=lambda m: m.name)
def test_declared_jacobian_sparsity_covers_the_dependencies(model: PlantModel) -> None:
    plant = gap_plant(model.name.removesuffix("_gap"))
    changes: dict[str, float] = {}
    for effect in plant.effects.values():
        for param in effect.params:
            changes[param.name] = param.probes[-1] if param.probes else param.initial()
    if model is HST_GAP:
        changes.update(gap_line_inertance_kg_m4=1e8, gap_ripple_angle_ref=1.0, gap_supply_droop_Pa_s_m3=1e10)
    p = dataclasses.replace(model.params_type(), **changes).to_array()
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = np.asarray(model.state_scales) * rng.uniform(0.2, 1.0, model.n_states)
        u = np.asarray(model.input_defaults, dtype=float) + rng.uniform(1.0, 5.0, model.n_inputs)
        f0 = model.evaluate_derivative(x, u, p)
        for j, rows in enumerate(model.jacobian_rows):
            if model.state_names[j] in ("angle_rad", "time_s"):
                continue  # phase states of the ripples: left out of the Jacobian on purpose
            trial = x.copy()
            trial[j] += 1e-6 * max(abs(x[j]), model.state_scales[j])
            changed = np.flatnonzero(
                np.abs(model.evaluate_derivative(trial, u, p) - f0) > 1e-12 * (1 + np.abs(f0))
            )
            assert set(changed.tolist()) <= set(rows), f"state {model.state_names[j]} -> {changed}"


def test_null_effects_give_the_nominal_cylinder_exactly() -> None:
    from hil_plant.rigs.cylinder.equations import CYLINDER, CylinderParams

    n = 600
    t = np.arange(n) * DT
    u = np.tile(CYLINDER.input_vector({"load_mass_kg": 10.0}), (n, 1))
    u[:, 0] = 30.0 * np.sign(np.sin(2 * np.pi * 2.0 * t))
    nominal = _run(CYLINDER, CylinderParams(), u)
    augmented = _run(CYLINDER_GAP, CYLINDER_GAP.params_type(), u)
    np.testing.assert_allclose(augmented, nominal, rtol=0, atol=1e-9)
    db = _run(CYLINDER_GAP, dataclasses.replace(CYLINDER_GAP.params_type(), **{"gap_dead_band_frac": 0.1}), u)
    velocity = CYLINDER.output_names.index("velocity_mm_s")
    assert np.max(np.abs(db[:, velocity])) < np.max(np.abs(nominal[:, velocity]))


def test_a_cylinder_supply_line_loses_r_q_squared_between_the_pump_s_gauge_and_the_valve() -> None:
    # the line sits between the pump's node (ps, what the gauge reads) and the valve's P port; in a
    # fast move the pump limits the flow (q = v A1 either way), so the valve meters from the same
    # port pressure and the gauge stands R q^2 higher
    from hil_plant.rigs.cylinder.equations import CYLINDER, CylinderParams

    n, loss = 400, 5e13
    u = np.tile(CYLINDER.input_vector({"load_mass_kg": 10.0}), (n, 1))
    u[100:, 0] = 40.0
    base = _run(CYLINDER_GAP, CYLINDER_GAP.params_type(), u)
    params = dataclasses.replace(CYLINDER_GAP.params_type(), **{"gap_supply_line_loss_Pa_s2_m6": loss})
    line = _run(CYLINDER_GAP, params, u)
    velocity = CYLINDER.output_names.index("velocity_mm_s")
    supply = CYLINDER.output_names.index("p_supply_bar")
    np.testing.assert_allclose(line[:100], base[:100], rtol=0, atol=1e-6)  # shut valve: no flow, no loss
    q = line[-1, velocity] / 1000.0 * CylinderParams().A1_m2
    assert line[-1, velocity] == pytest.approx(base[-1, velocity], rel=1e-3)
    assert (line[-1, supply] - base[-1, supply]) * 1e5 == pytest.approx(loss * q * q, rel=0.02)
    assert loss * q * q > 1.5e5  # a drop a gauge shows


def test_a_hose_loses_r_l_q_plus_r_q_squared_in_series_with_the_metering_edge() -> None:
    # the form: the edge passes q = K sqrt(p_P - p_port), and the line between the gauge and the P
    # port loses R_l q + R q|q| of that same flow, in either direction
    gain, laminar, loss = 1.0e-8, 5.0e9, 8.4e13
    for p_port in (10e5, 45e5, 70e5):
        p_fed = laminar_line_loss_supply_pressure(gain, 57e5, p_port, laminar, loss)
        q = gain * np.sign(p_fed - p_port) * np.sqrt(abs(p_fed - p_port))
        assert 57e5 - p_fed == pytest.approx(laminar * q + loss * q * abs(q), rel=1e-9)
    # without the laminar part it is the turbulent line, bit for bit; without a valve, no loss
    for p_port in (10e5, 70e5):
        plain = line_loss_supply_pressure(gain, 57e5, p_port, loss)
        assert laminar_line_loss_supply_pressure(gain, 57e5, p_port, 0.0, loss) == plain
    assert laminar_line_loss_supply_pressure(0.0, 57e5, 10e5, laminar, loss) == 57e5


def test_a_cylinder_hose_with_a_laminar_loss_draws_the_gauge_up_by_both_parts() -> None:
    # the rig's line form: with the same fast move as the turbulent line's test, the gauge stands
    # R_l q + R q^2 above the P port, and the laminar part acts only with the line on (R > 0)
    from hil_plant.rigs.cylinder.equations import CYLINDER, CylinderParams

    n, laminar, loss = 400, 3e10, 1e13
    u = np.tile(CYLINDER.input_vector({"load_mass_kg": 10.0}), (n, 1))
    u[100:, 0] = 40.0
    base = _run(CYLINDER_GAP, CYLINDER_GAP.params_type(), u)
    values = {"gap_supply_line_loss_Pa_s2_m6": loss, "gap_supply_line_laminar_Pa_s_m3": laminar}
    hose = _run(CYLINDER_GAP, dataclasses.replace(CYLINDER_GAP.params_type(), **values), u)
    velocity = CYLINDER.output_names.index("velocity_mm_s")
    supply = CYLINDER.output_names.index("p_supply_bar")
    q = hose[-1, velocity] / 1000.0 * CylinderParams().A1_m2
    assert hose[-1, velocity] == pytest.approx(base[-1, velocity], rel=1e-3)
    drop = laminar * q + loss * q * q
    assert (hose[-1, supply] - base[-1, supply]) * 1e5 == pytest.approx(drop, rel=0.02)
    assert laminar * q > 2.0 * loss * q * q  # the laminar part shows on its own
    off = dataclasses.replace(CYLINDER_GAP.params_type(), **{"gap_supply_line_laminar_Pa_s_m3": laminar})
    np.testing.assert_array_equal(_run(CYLINDER_GAP, off, u), base)


def test_a_cylinder_accumulator_adds_its_gas_s_compliance_to_the_supply_node() -> None:
    # dps/dt = k_eff q_net with 1 / k_eff = Vs / beta + V_g (p_set / p)^(1/n) / (n p), absolute
    from hil_plant.rigs.cylinder.equations import CYLINDER, CylinderParams

    rig = CylinderParams()
    gas_m3, n = 1e-4, 1.4
    params = dataclasses.replace(CYLINDER_GAP.params_type(), **{"gap_accumulator_gas_m3": gas_m3})
    base = CYLINDER_GAP.params_type()
    names = CYLINDER_GAP.state_names
    x = np.zeros(CYLINDER_GAP.n_states)
    x[names.index("spool_frac")] = 0.8
    x[names.index("position_m")] = 0.1
    x[names.index("p1_Pa")], x[names.index("p2_Pa")], x[names.index("ps_Pa")] = 10e5, 30e5, 40e5
    u = CYLINDER.input_vector({"load_mass_kg": 10.0, "valve_cmd_pct": 80.0})
    supply = names.index("ps_Pa")
    plain = CYLINDER_GAP.evaluate_derivative(x, u, base.to_array())[supply]
    charged = CYLINDER_GAP.evaluate_derivative(x, u, params.to_array())[supply]
    assert plain < -1e5  # the open valve draws the node down
    k_node = rig.bulk_modulus_Pa / rig.supply_volume_m3
    p_abs, p_set_abs = 41e5, rig.relief_crack_Pa + 1e5
    compliance = gas_m3 * (p_set_abs / p_abs) ** (1 / n) / (n * p_abs)
    assert charged / plain == pytest.approx(1.0 / (1.0 + k_node * compliance), rel=1e-9)
    # a fast move then sags the supply a few bar where the bare node sagged tens
    steps = 400
    inputs = np.tile(CYLINDER.input_vector({"load_mass_kg": 10.0}), (steps, 1))
    inputs[100:150, 0] = 40.0
    reading = CYLINDER.output_names.index("p_supply_bar")
    bare = _run(CYLINDER_GAP, base, inputs)[:, reading]
    with_gas = _run(CYLINDER_GAP, params, inputs)[:, reading]
    assert bare[0] - bare.min() > 10.0
    assert with_gas[0] - with_gas.min() < 0.25 * (bare[0] - bare.min())


def test_a_worn_cylinder_pump_slips_in_proportion_to_the_pressure_it_delivers_against() -> None:
    # dps/dt = k (Qs - C_s ps - q_relief - q_drawn): the slip takes C_s ps from the supply node,
    # and the pump-limited ratio's null leaves it alone
    from hil_plant.rigs.cylinder.equations import CYLINDER, CylinderParams

    rig = CylinderParams()
    slip = 2e-12
    base = CYLINDER_GAP.params_type()
    params = dataclasses.replace(base, **{"gap_pump_slip_m3_s_Pa": slip})
    names = CYLINDER_GAP.state_names
    x = np.zeros(CYLINDER_GAP.n_states)
    x[names.index("position_m")] = 0.1
    x[names.index("p1_Pa")], x[names.index("p2_Pa")] = 10e5, 30e5
    u = CYLINDER.input_vector({"load_mass_kg": 10.0, "valve_cmd_pct": 30.0})
    supply = names.index("ps_Pa")
    k_node = rig.bulk_modulus_Pa / rig.supply_volume_m3
    for ps_Pa in (20e5, 50e5):
        x[supply] = ps_Pa
        plain = CYLINDER_GAP.evaluate_derivative(x, u, base.to_array())
        worn = CYLINDER_GAP.evaluate_derivative(x, u, params.to_array())
        # (the cavitation guard's factor is 1 within 1e-7 this far above the vapour pressure)
        assert plain[supply] - worn[supply] == pytest.approx(k_node * slip * ps_Pa, rel=1e-6)
        others = [i for i in range(len(names)) if i != supply]
        np.testing.assert_array_equal(worn[others], plain[others])
    # held shut, the worn pump's supply settles below the healthy one's: the relief passes what the
    # slip does not take (Qs - C_s ps = q_relief(ps))
    inputs = np.tile(CYLINDER.input_vector({"load_mass_kg": 10.0}), (2000, 1))
    reading = CYLINDER.output_names.index("p_supply_bar")
    healthy = _run(CYLINDER_GAP, base, inputs)[-1, reading]
    sagged = _run(CYLINDER_GAP, params, inputs)[-1, reading]
    lost = slip * sagged * 1e5 / rig.pump_flow_m3_s
    assert healthy - sagged == pytest.approx(lost * rig.relief_override_Pa / 1e5, rel=0.05)
    assert healthy - sagged > 0.3  # a gauge shows it


@pytest.mark.parametrize("name", ["hst", "cylinder"])
def test_fit_models_carry_the_phase_columns_of_their_ripples(name: str) -> None:
    """The gap plants' copies of the models declare what their phase states (angle, time) drive:
    the fits run with the ripples on, where those couplings are stiff (the current ripple reaches
    the spool through wn^2)."""
    plant = gap_plant(name)
    model = plant.model
    changes: dict[str, float] = {}
    for effect in plant.effects.values():
        for param in effect.params:
            changes[param.name] = param.probes[-1] if param.probes else param.initial()
    # the hst ripple phased by the model's angle, then by the logged one
    variants = [{"gap_ripple_angle_ref": 0.0}, {"gap_ripple_angle_ref": 1.0}] if name == "hst" else [{}]
    rng = np.random.default_rng(5)
    for variant in variants:
        p = dataclasses.replace(model.params_type(), **{**changes, **variant}).to_array()
        for _ in range(5):
            x = np.asarray(model.state_scales) * rng.uniform(0.2, 1.0, model.n_states)
            u = np.asarray(model.input_defaults, dtype=float) + rng.uniform(1.0, 5.0, model.n_inputs)
            f0 = model.evaluate_derivative(x, u, p)
            for j, state in enumerate(model.state_names):
                if state not in ("angle_rad", "time_s"):
                    continue
                trial = x.copy()
                trial[j] += 1e-3
                changed = np.flatnonzero(
                    np.abs(model.evaluate_derivative(trial, u, p) - f0) > 1e-9 * (1 + np.abs(f0))
                )
                assert set(changed.tolist()) <= set(model.jacobian_rows[j]), f"{state} -> {changed}"


def test_a_strong_drive_ripple_simulates_at_one_substep_as_the_fits_do() -> None:
    """A 0.5 mA, 50 Hz current ripple over a command through zero: finite, close to a finely
    stepped run, and hardly a frame refined (with the time column left out of the Jacobian most
    frames were, and a fit saw the ripple diverge)."""
    model = gap_plant("hst").model
    t = np.arange(3000) * DT
    current = 4.0 * np.cos(2.0 * np.pi * 0.5 * t)
    u = _hst_inputs(current, 2e10)
    params = HstGapParams(gap_current_sin_mA=0.5, gap_current_freq_Hz=50.0)
    x0 = steady_state(model, params, u[0])
    runs = {}
    refined = {}
    for substeps in (1, 8):
        solver = Solver(model, params, DT, substeps, refresh_jacobian=False)
        _, readings, done = solver.run(x0, u)
        assert done == u.shape[0]
        runs[substeps] = readings[:-1, PMI]
        refined[substeps] = solver.refined_frames
    # without the time column: 2310 of the 3000 frames refined and 11 % of the range off
    assert refined[1] <= 0.01 * u.shape[0]
    span = float(np.ptp(runs[8]))
    assert float(np.sqrt(np.mean((runs[1] - runs[8]) ** 2))) < 0.01 * span
