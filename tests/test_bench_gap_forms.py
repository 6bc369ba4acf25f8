"""The truth simulator's effects in their other physical families (``hil_plant.bench.gap_truth``'s
second table; the ``hst_forms`` case family of ``hil-plant bench gap``): each form follows its own
physics, is off at its null, and the case family builds each of them at two strengths."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hil_plant.bench.gap_cases import FORMS, case_rig, family_cases
from hil_plant.bench.gap_truth import (
    N_STATES,
    TruthParams,
    _array,
    _stiffness,
    initial_state,
    simulate_truth,
    truth_derivative,
)
from hil_plant.gap.effects import EFFECT_IDS

RPL_NSM5 = 5.0e9


def _derivative(params: TruthParams, x: np.ndarray, current_mA: float = 0.0) -> np.ndarray:
    dx = np.empty(N_STATES)
    table = np.full(4, current_mA)
    truth_derivative(0.0, x, _array(params), table, np.full(4, RPL_NSM5), np.zeros(4), dx)
    return dx


def _load_flow_m3_s(params: TruthParams, dp_Pa: float) -> float:
    """What the loading valve passes at dp above the back pressure, the shaft still (so the pump
    line's pressure falls at that flow over its stiffness)."""
    x = initial_state(params, 0.0)
    x[7] = params.Pbp + dp_Pa
    stiffness = _stiffness(params.Kpp * params.hose_ratio, x[7], params.air_fraction, params.air_exponent)
    return float(-_derivative(params, x)[7] / stiffness)


def test_the_linear_loading_valve_stands_where_no_form_is_set() -> None:
    params = TruthParams()
    for dp_Pa in (2.0e5, 10.0e5, 40.0e5):
        assert _load_flow_m3_s(params, dp_Pa) == pytest.approx(dp_Pa / RPL_NSM5, rel=1e-12)


def test_the_orifice_form_follows_the_square_root_law_and_matches_the_linear_law_at_its_match() -> None:
    params = TruthParams(orifice_transition_Pa=1.0e5)
    match = params.orifice_match_Pa
    assert _load_flow_m3_s(params, match) == pytest.approx(match / RPL_NSM5, rel=1e-12)
    # four times the drop, about twice the flow (a laminar valve would pass four times)
    ratio = _load_flow_m3_s(params, 4.0 * match) / _load_flow_m3_s(params, match)
    assert 1.9 < ratio < 2.2
    # far below the transition it is laminar again: the flow is proportional to the drop
    small = _load_flow_m3_s(params, 0.02e5) / _load_flow_m3_s(params, 0.01e5)
    assert small == pytest.approx(2.0, rel=0.01)


def test_the_cracking_poppet_holds_below_its_cracking_pressure_and_passes_the_linear_flow_at_match() -> None:
    params = TruthParams(crack_Pa=3.0e5)
    linear_at_half_crack = 1.5e5 / RPL_NSM5
    assert abs(_load_flow_m3_s(params, 1.5e5)) < 0.01 * linear_at_half_crack
    match = params.orifice_match_Pa
    assert _load_flow_m3_s(params, match) == pytest.approx(match / RPL_NSM5, rel=1e-9)
    assert _load_flow_m3_s(params, -match) == pytest.approx(-_load_flow_m3_s(params, match), rel=1e-12)


def _settled_supply(params: TruthParams, current_mA: float) -> tuple[float, np.ndarray]:
    """The supply pressure at the valve's port (Pa) and the last state after 0.3 s at a held
    current, the rig settled at it first."""
    n = 3001
    states = simulate_truth(params, np.full(n, current_mA), np.full(n, RPL_NSM5), 0.3, seed=1)
    return float(states[-1, 10]), states[-1]


def test_the_supply_hose_sags_by_its_loss_at_the_flow_drawn() -> None:
    params = TruthParams(supply_line_R_Pa_s2_m6=25.0e5 / 3.0e-4**2)
    p_port, x = _settled_supply(params, 10.0)
    q_line = x[19]
    assert q_line > 1.0e-4  # the valve draws this through the hose
    loss = (params.supply_line_R_Pa_s2_m6 * abs(q_line) + params.supply_line_laminar_Nsm5) * q_line
    assert p_port == pytest.approx(params.Psup - loss, abs=0.05e5)
    assert params.Psup - p_port > 5.0e5


def test_the_pump_limited_supply_holds_its_setting_until_the_valve_asks_more_than_the_pump_gives() -> None:
    params = TruthParams(pump_limit_m3_s=1.2e-4)
    at_low_flow, _ = _settled_supply(params, 2.0)
    assert params.Psup <= at_low_flow < params.Psup + 1.0e5  # the relief valve holds the setting
    at_high_flow, _ = _settled_supply(params, 12.0)
    assert at_high_flow < params.Psup - 5.0e5  # the pump cannot keep up: the supply sags


def test_the_air_follows_the_gas_law_of_its_exponent() -> None:
    """The air's compliance beside the oil's, (K_oil / K - 1), falls as V_air / (n p) with
    V_air = x (p0 / p)^(1/n): as 1/p^2 for isothermal air (Boyle), as 1/p^(1 + 1/1.4) adiabatic."""
    k, air = 1.0e14, 0.02

    def air_compliance(p_gauge_Pa: float, n: float) -> float:
        return _stiffness(k, p_gauge_Pa, 0.0, n) / _stiffness(k, p_gauge_Pa, air, n) - 1.0

    p1_abs, p2_abs = 20.0e5, 40.0e5
    for n, exponent in ((1.0, 2.0), (1.4, 1.0 + 1.0 / 1.4)):
        ratio = air_compliance(p1_abs - 1.0e5, n) / air_compliance(p2_abs - 1.0e5, n)
        assert ratio == pytest.approx((p2_abs / p1_abs) ** exponent, rel=1e-9)
    assert _stiffness(k, 20.0e5, 0.0, 1.0) == _stiffness(k, 20.0e5, 0.0, 1.4)  # no air, no exponent


def test_the_static_friction_map_decays_exponentially_from_breakaway() -> None:
    params = TruthParams(stribeck_excess_Nm=5.0)
    x = initial_state(params, 0.0)
    x[3] = x[4] = 30.0e5  # no motor torque
    x[7] = params.Pbp  # and no pump torque

    def friction_Nm(speed_rad_s: float) -> float:
        x[5] = speed_rad_s
        return float(-_derivative(params, x)[5] * params.J)

    for speed in (0.2, 2.0, 10.0):  # well above the 0.02 rad/s regularisation
        excess = params.stribeck_excess_Nm * math.exp(-speed / params.stribeck_speed_rad_s)
        assert friction_Nm(speed) == pytest.approx(params.Tst + excess + params.Rl * speed, rel=1e-6)


def test_the_forms_family_hides_each_form_at_two_strengths_and_nothing_else() -> None:
    cases = family_cases("hst_forms")
    assert {(h.effect_id, h.form) for c in cases for h in c.hidden} == set(FORMS)
    assert len(cases) == 2 * len(FORMS) and len({c.name for c in cases}) == len(cases)
    assert all(len(c.hidden) == 1 and c.hidden[0].effect_id in EFFECT_IDS for c in cases)
    bare = TruthParams()
    changed = {}
    for case in cases:
        rig, _ = case_rig(case)
        # the nominal parameters are perturbed by up to 3 % in every family: what moved more is hidden
        changed[case.name] = {
            f.name
            for f in dataclasses.fields(TruthParams)
            if not math.isclose(getattr(rig, f.name), getattr(bare, f.name), rel_tol=0.031)
        }
    assert changed["load_valve_nonlinear~cracking@1"] == {"crack_Pa"}
    assert changed["load_valve_nonlinear~orifice@1"] == {"orifice_transition_Pa"}
    assert changed["supply_pressure_droop~line@1"] == {"supply_line_R_Pa_s2_m6"}
    assert changed["supply_pressure_droop~pump_limited@1"] == {"pump_limit_m3_s"}
    assert changed["friction_stiction~static@1"] == {"stribeck_excess_Nm"}
    assert changed["bulk_modulus~isothermal@1"] == {"air_fraction", "hose_ratio", "air_exponent"}
