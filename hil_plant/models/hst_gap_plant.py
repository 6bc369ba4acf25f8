"""Plant ``hst_gap``: the hst plant (Dasgupta 2006) with every effect of the gap library switchable.

The nominal equations are those of ``hil_plant.rigs.hst.equations`` (eqs. 3.1-3.8, 5.2), reusing its
component functions; the effects' physical forms are in ``hil_plant.models.effects``. With every
effect parameter at its null value (the defaults) the trajectory is the hst plant's: the diagnosis
compares the nominal model and each candidate on one compiled plant, changing only parameters.

States x (units): the hst plant's 0..6 (spool mA, spool rate mA/s, Pmi Pa, Pmo Pa, w rad/s,
angle rad, Ppp Pa), then::

    7  load_z           Bouc-Wen state of the load friction, -1..1
    8  time_s           time, integrated exactly (x8' = 1): the phase of the drive current ripple
    9  p_valve_a_Pa     pressure at the valve's port A (line_dynamics; else frozen)
    10 q_line_a_m3_s    flow from valve port A to the motor inlet through the line
    11 p_valve_b_Pa     pressure at the valve's port B
    12 q_line_b_m3_s    flow from the motor outlet to valve port B

Inputs: the hst plant's two, then ``ref_angle_rad``, ``ref_speed_rad_s``, ``ref_time_s``: the logged
shaft angle and speed at the start of each frame and the frame's start time. With
``gap_ripple_angle_ref`` on, the piston ripple is phased by that logged angle instead of the model's.

Equations with the effects (symbols of hst_plant and effects)::

    i      = clip(isv + a_i sin(2 pi f_i t) + b_i cos(2 pi f_i t), +-i_rated)
    spool:   x'' = (r_wn wn)^2 (i - x) - 2 (r_z zeta)(r_wn wn) x'
    valve:   V1, V2 = four_way(dead_band(x, x_db), kf, p_S,eff, Pt, p_A, p_B);  p_A = Pmi, p_B = Pmo
             without lines, the valve-side pressures with them; p_S,eff = Psupl - k_d V_S, V_S the
             flow the supply delivers
    ports:   K_i(p) = r_K Kpm / (1 + beta_oil x_air p_atm / p_abs^2)
             without lines: eqs. 3.4-3.5 with K_i;  with lines (inertance L, resistance R_l):
             p_A' = 2K (V1 - q_a), Pmi' = 2K (q_a - lkg - D w), q_a' = (p_A - Pmi - R_l q_a)/L, ...
    leaks:   f_ext Pmi / Rlkg, f_ext Pmo / Rlkg, f_cross (Pmi - Pmo) / Ripl
    shaft:   J w' = (Pmi - Pmo) D(theta) - Tst tanh(w/w_s) - T_s(w) - Rl w - Dp (Ppp - Pbp) - T_y z
             D(theta) = Dm (1 + a_r cos(k theta) + b_r sin(k theta)),  z' Bouc-Wen in w
             theta the model's angle, or ref_angle + ref_speed (t - ref_time) with the reference
    pump:    Ppp' = K_pp(Ppp) (Dp w - Vpl(Ppp - Pbp)), Vpl cracking-pressure law when p_crack > 0,
             times the poppet's opening f(dp / p_f) when p_f > 0 (effects module)

The line option changes the structure (two more volumes and two flows), so it is switched on by
L > 0 rather than reached continuously: the screen probes it at finite inertances.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from hil_plant.models.base import FloatArray, ModelParams, PlantModel
from hil_plant.models.effects import (
    air_stiffness_factor,
    bouc_wen_rate,
    current_ripple,
    displacement_ripple,
    drooped_supply_pressure,
    line_flow_rate,
    poppet_opening,
    stribeck_excess,
)
from hil_plant.models.fluid import pressure_rate
from hil_plant.models.friction import friction_force
from hil_plant.models.motor import displacement_torque
from hil_plant.models.relief import loading_valve_flow
from hil_plant.models.valve import clip, dead_band, four_way_flows
from hil_plant.rigs.hst.equations import CAVITATION_FLOOR_PA, M3S_TO_LPM, PA_PER_BAR, HstParams


@dataclass(frozen=True)
class HstGapParams(HstParams):
    """HstParams plus the effect parameters; every default is the effect's null value."""

    gap_dead_band_mA: float = 0.0
    gap_stiction_excess_Nm: float = 0.0
    gap_stribeck_speed_rad_s: float = 1.0
    gap_load_crack_Pa: float = 0.0
    gap_load_full_open_Pa: float = 0.0
    gap_load_stop_sharpness: float = 3.0
    gap_ripple_cos: float = 0.0
    gap_ripple_sin: float = 0.0
    gap_ripple_pistons: float = 9.0
    gap_ripple_angle_ref: bool = False
    gap_air_fraction: float = 0.0
    gap_stiffness_ratio: float = 1.0
    gap_oil_bulk_modulus_Pa: float = 1.5e9
    gap_line_inertance_kg_m4: float = 0.0
    gap_line_resistance_Nsm5: float = 1.0e9
    gap_spool_wn_ratio: float = 1.0
    gap_spool_zeta_ratio: float = 1.0
    gap_supply_droop_Pa_s_m3: float = 0.0
    gap_cross_leak_factor: float = 1.0
    gap_external_leak_factor: float = 1.0
    gap_current_sin_mA: float = 0.0
    gap_current_cos_mA: float = 0.0
    gap_current_freq_Hz: float = 0.0
    gap_load_yield_Nm: float = 0.0
    gap_load_yield_angle_rad: float = 0.05
    gap_load_shape_n: float = 1.0
    gap_load_beta: float = 0.5

    BOUNDS: ClassVar[dict[str, tuple[float, float]]] = {
        **HstParams.BOUNDS,
        "gap_dead_band_mA": (0.0, 15.0),
        "gap_stiction_excess_Nm": (0.0, 100.0),
        "gap_stribeck_speed_rad_s": (1e-3, 100.0),
        "gap_load_crack_Pa": (0.0, 5e7),
        "gap_load_full_open_Pa": (0.0, 5e7),
        "gap_load_stop_sharpness": (1.0, 10.0),
        "gap_ripple_cos": (-0.5, 0.5),
        "gap_ripple_sin": (-0.5, 0.5),
        "gap_ripple_pistons": (1.0, 31.0),
        "gap_air_fraction": (0.0, 0.2),
        "gap_stiffness_ratio": (0.01, 10.0),
        "gap_oil_bulk_modulus_Pa": (1e8, 1e10),
        "gap_line_inertance_kg_m4": (0.0, 1e12),
        "gap_line_resistance_Nsm5": (0.0, 1e13),
        "gap_spool_wn_ratio": (0.01, 10.0),
        "gap_spool_zeta_ratio": (0.05, 20.0),
        "gap_supply_droop_Pa_s_m3": (0.0, 1e13),
        "gap_cross_leak_factor": (0.0, 1000.0),
        "gap_external_leak_factor": (0.0, 1000.0),
        "gap_current_sin_mA": (-20.0, 20.0),
        "gap_current_cos_mA": (-20.0, 20.0),
        "gap_current_freq_Hz": (0.0, 500.0),
        "gap_load_yield_Nm": (0.0, 100.0),
        "gap_load_yield_angle_rad": (1e-5, 10.0),
        "gap_load_shape_n": (0.5, 5.0),
        "gap_load_beta": (0.0, 1.0),
    }


_I = HstGapParams.index
_KF, _WN, _ZETA, _IRATED = (
    _I("kf_m3_s_per_mA_sqrtPa"),
    _I("spool_wn_rad_s"),
    _I("spool_zeta"),
    _I("rated_current_mA"),
)
_PSUP, _PTANK, _PBP = _I("Psupl_Pa"), _I("Ptank_Pa"), _I("Pbp_Pa")
_RLKG, _RIPL, _RL, _TST, _VREG = (
    _I("Rlkg_Nsm5"),
    _I("Ripl_Nsm5"),
    _I("Rl_Nms_rad"),
    _I("Tst_Nm"),
    _I("friction_v_reg_rad_s"),
)
_J, _DM, _DP, _KPM, _KPP = _I("J_kgm2"), _I("Dm_m3_rad"), _I("Dp_m3_rad"), _I("Kpm_Nm5"), _I("Kpp_Nm5")
_DPLAM, _PCAV = _I("orifice_dp_lam_Pa"), _I("p_cavitation_Pa")
_DB_ON, _DB, _NL_ON, _CRACK = (
    _I("dead_band_enabled"),
    _I("dead_band_mA"),
    _I("load_valve_nonlinear"),
    _I("load_valve_crack_Pa"),
)
_G_DB = _I("gap_dead_band_mA")
_G_STIC, _G_VSTR = _I("gap_stiction_excess_Nm"), _I("gap_stribeck_speed_rad_s")
_G_CRACK, _G_FULL, _G_SHARP = (
    _I("gap_load_crack_Pa"),
    _I("gap_load_full_open_Pa"),
    _I("gap_load_stop_sharpness"),
)
_G_RC, _G_RS, _G_NP = _I("gap_ripple_cos"), _I("gap_ripple_sin"), _I("gap_ripple_pistons")
_G_REF = _I("gap_ripple_angle_ref")
_G_AIR, _G_KR, _G_BETA = _I("gap_air_fraction"), _I("gap_stiffness_ratio"), _I("gap_oil_bulk_modulus_Pa")
_G_L, _G_RLINE = _I("gap_line_inertance_kg_m4"), _I("gap_line_resistance_Nsm5")
_G_WNR, _G_ZR = _I("gap_spool_wn_ratio"), _I("gap_spool_zeta_ratio")
_G_DROOP = _I("gap_supply_droop_Pa_s_m3")
_G_FX, _G_FE = _I("gap_cross_leak_factor"), _I("gap_external_leak_factor")
_G_IS, _G_IC, _G_IF = _I("gap_current_sin_mA"), _I("gap_current_cos_mA"), _I("gap_current_freq_Hz")
_G_TY, _G_XY, _G_N, _G_BW = (
    _I("gap_load_yield_Nm"),
    _I("gap_load_yield_angle_rad"),
    _I("gap_load_shape_n"),
    _I("gap_load_beta"),
)


@njit(cache=True)
def ripple_order(pistons: float) -> float:
    """Ripple periods per revolution: 2N for an odd number of pistons, N for an even one."""
    n = round(pistons)
    return 2.0 * n if n % 2 == 1 else 1.0 * n


@njit(cache=True)
def _valve_port_flows(x: FloatArray, p: FloatArray) -> tuple[float, float]:
    """(V1, V2) with dead band, supply droop and, when lines are on, the valve-side pressures."""
    opening = x[0]
    if p[_DB_ON] > 0.5:
        opening = dead_band(opening, p[_DB])
    if p[_G_DB] > 0.0:
        opening = dead_band(opening, p[_G_DB])
    if p[_G_L] > 0.0:
        p_a, p_b = x[9], x[11]
    else:
        p_a, p_b = x[2], x[3]
    p_supply = p[_PSUP]
    droop = p[_G_DROOP]
    if droop > 0.0:
        # the supply feeds port A for x >= 0, port B for x < 0 (Dasgupta eqs. 3.1-3.2 crossed)
        p_fed = p_a if opening >= 0.0 else p_b
        p_supply = drooped_supply_pressure(abs(opening) * p[_KF], p[_PSUP], p_fed, droop, p[_DPLAM])
    return four_way_flows(opening, p[_KF], p_supply, p[_PTANK], p_a, p_b, p[_DPLAM])


@njit(cache=True)
def hst_gap_derivative(x: FloatArray, u: FloatArray, p: FloatArray, dxdt: FloatArray) -> None:
    """dx/dt of the hst plant with the gap library's effects (module docstring)."""
    wn = p[_WN] * p[_G_WNR]
    zeta = p[_ZETA] * p[_G_ZR]
    current = u[0] + current_ripple(x[8], p[_G_IS], p[_G_IC], p[_G_IF])
    current = clip(current, -p[_IRATED], p[_IRATED])
    dxdt[0] = x[1]
    dxdt[1] = wn * wn * (current - x[0]) - 2.0 * zeta * wn * x[1]

    p_in, p_out, omega, angle, p_pump = x[2], x[3], x[4], x[5], x[6]
    q_in, q_out = _valve_port_flows(x, p)
    leak_in = p[_G_FE] * p_in / p[_RLKG]
    leak_out = p[_G_FE] * p_out / p[_RLKG]
    leak_cross = p[_G_FX] * (p_in - p_out) / p[_RIPL]
    ripple_angle = angle
    if p[_G_REF] > 0.5:
        # the ripple is locked to the real shaft: the logged angle, carried through the frame at the
        # logged speed (a model angle drifts from it by the integral of any speed error)
        ripple_angle = u[2] + u[3] * (x[8] - u[4])
    ripple = displacement_ripple(ripple_angle, ripple_order(p[_G_NP]), p[_G_RC], p[_G_RS])
    displacement = p[_DM] * ripple
    displacement_flow = displacement * omega
    stiffness = p[_KPM] * p[_G_KR]
    k_in = stiffness * air_stiffness_factor(p_in, p[_G_AIR], p[_G_BETA])
    k_out = stiffness * air_stiffness_factor(p_out, p[_G_AIR], p[_G_BETA])
    pcav = p[_PCAV]
    if p[_G_L] > 0.0:
        # half of each port volume at the valve, half at the motor, joined by the line
        p_va, q_a, p_vb, q_b = x[9], x[10], x[11], x[12]
        k_va = 2.0 * stiffness * air_stiffness_factor(p_va, p[_G_AIR], p[_G_BETA])
        k_vb = 2.0 * stiffness * air_stiffness_factor(p_vb, p[_G_AIR], p[_G_BETA])
        dxdt[9] = pressure_rate(k_va, p_va, pcav, q_in - q_a)
        dxdt[10] = line_flow_rate(p_va, p_in, q_a, p[_G_L], p[_G_RLINE])
        dxdt[11] = pressure_rate(k_vb, p_vb, pcav, q_b - q_out)
        dxdt[12] = line_flow_rate(p_out, p_vb, q_b, p[_G_L], p[_G_RLINE])
        dxdt[2] = pressure_rate(2.0 * k_in, p_in, pcav, q_a - leak_in - leak_cross - displacement_flow)
        dxdt[3] = pressure_rate(2.0 * k_out, p_out, pcav, leak_cross + displacement_flow - leak_out - q_b)
    else:
        dxdt[9] = 0.0
        dxdt[10] = 0.0
        dxdt[11] = 0.0
        dxdt[12] = 0.0
        dxdt[2] = pressure_rate(k_in, p_in, pcav, q_in - leak_in - leak_cross - displacement_flow)
        dxdt[3] = pressure_rate(k_out, p_out, pcav, leak_cross + displacement_flow - leak_out - q_out)

    torque = (
        displacement_torque(p_in, p_out, displacement)
        - friction_force(omega, p[_TST], p[_RL], p[_VREG], 0.0, 0.0)
        - stribeck_excess(omega, p[_G_STIC], p[_G_VSTR], p[_VREG])
        - displacement_torque(p_pump, p[_PBP], p[_DP])
        - p[_G_TY] * x[7]
    )
    dxdt[4] = torque / p[_J]
    dxdt[5] = omega
    if p[_G_TY] > 0.0:
        dxdt[7] = bouc_wen_rate(x[7], omega, p[_G_XY], p[_G_N], p[_G_BW])
    else:
        dxdt[7] = 0.0
    dxdt[8] = 1.0
    crack = p[_CRACK]
    nonlinear = p[_NL_ON] > 0.5
    if p[_G_CRACK] > 0.0:
        crack = p[_G_CRACK]
        nonlinear = True
    q_load = loading_valve_flow(p_pump - p[_PBP], u[1], nonlinear, crack)
    if p[_G_FULL] > 0.0:
        q_load *= poppet_opening(p_pump - p[_PBP], p[_G_FULL], p[_G_SHARP])
    k_pump = p[_KPP] * p[_G_KR] * air_stiffness_factor(p_pump, p[_G_AIR], p[_G_BETA])
    dxdt[6] = pressure_rate(k_pump, p_pump, pcav, p[_DP] * omega - q_load)


@njit(cache=True)
def hst_gap_outputs(x: FloatArray, u: FloatArray, p: FloatArray, y: FloatArray) -> None:
    """The hst plant's canonical readings (order of HST.output_names)."""
    q_in, q_out = _valve_port_flows(x, p)
    y[0] = x[0]
    y[1] = x[2] / PA_PER_BAR
    y[2] = x[3] / PA_PER_BAR
    y[3] = x[6] / PA_PER_BAR
    y[4] = x[4]
    y[5] = x[5]
    y[6] = q_in * M3S_TO_LPM
    y[7] = q_out * M3S_TO_LPM
    y[8] = displacement_torque(x[6], p[_PBP], p[_DP])


def prepare_state(x: FloatArray, p: FloatArray) -> None:
    """Make the effect states consistent with the plant states at the start of a window.

    A window of a fit starts from a state of the nominal trajectory; the line pressures and flows
    and the load's hysteresis state are set to what a running plant would have there.
    """
    x[9] = x[2]
    x[11] = x[3]
    q_in, q_out = _valve_port_flows_py(x, p)
    x[10] = q_in
    x[12] = q_out
    # a load that has been turning is sliding: its hysteresis state sits at sign(w)
    x[7] = float(np.tanh(x[4] / 0.5)) if p[_G_TY] > 0.0 else 0.0


def _valve_port_flows_py(x: FloatArray, p: FloatArray) -> tuple[float, float]:
    # the nominal path (lines off) gives the flow the line carries in steady operation
    saved = p[_G_L]
    p[_G_L] = 0.0
    try:
        return _valve_port_flows(x, p)
    finally:
        p[_G_L] = saved


def _initial_guess(params: ModelParams, u: FloatArray) -> FloatArray:
    assert isinstance(params, HstGapParams)
    current = float(np.clip(u[0], -params.rated_current_mA, params.rated_current_mA))
    half = 0.5 * (params.Psupl_Pa + params.Ptank_Pa)
    return np.array(
        [current, 0.0, half, half, 0.0, 0.0, params.Pbp_Pa, 0.0, 0.0, half, 0.0, half, 0.0],
        dtype=np.float64,
    )


HST_GAP = PlantModel(
    name="hst_gap",
    paper="Dasgupta, Watton, Pan (2006), with the effects of hil_plant.models.effects",
    params_type=HstGapParams,
    state_names=(
        "spool_mA",
        "spool_rate_mA_s",
        "Pmi_Pa",
        "Pmo_Pa",
        "omega_rad_s",
        "angle_rad",
        "Ppp_Pa",
        "load_z",
        "time_s",
        "p_valve_a_Pa",
        "q_line_a_m3_s",
        "p_valve_b_Pa",
        "q_line_b_m3_s",
    ),
    state_scales=(1.0, 1.0e3, 1.0e6, 1.0e6, 10.0, 1.0, 1.0e6, 1.0, 1.0, 1.0e6, 1.0e-5, 1.0e6, 1.0e-5),
    # the hst inputs, then the logged shaft angle, speed and the frame's start time: the phase
    # reference of the piston ripple when the run logs the angle (gap_ripple_angle_ref)
    input_names=(
        "valve_current_mA",
        "load_resistance_Nsm5",
        "ref_angle_rad",
        "ref_speed_rad_s",
        "ref_time_s",
    ),
    input_defaults=(0.0, 5.0e9, 0.0, 0.0, 0.0),
    input_limits=((-1000.0, 1000.0), (1.0e8, 1.0e14), (-1e12, 1e12), (-1e6, 1e6), (0.0, 1e9)),
    output_names=(
        "spool_pos_mA",
        "p_motor_in_bar",
        "p_motor_out_bar",
        "p_pump_bar",
        "speed_rad_s",
        "angle_rad",
        "flow_in_lpm",
        "flow_out_lpm",
        "torque_load_Nm",
    ),
    derivative=hst_gap_derivative,
    outputs=hst_gap_outputs,
    initial_guess=_initial_guess,
    steady_free=(True, True, True, True, True, False, True, True, False, True, True, True, True),
    # column j -> the derivatives that may depend on x_j (tests check it by finite differences,
    # except the two phase states, see below)
    jacobian_rows=(
        (1, 2, 3, 9, 11),  # spool -> its rate, valve flows into the ports or the valve-side volumes
        (0, 1),
        (2, 3, 4, 9, 10, 11),  # Pmi -> ports, shaft, line a; supply droop couples the valve side
        (2, 3, 4, 9, 11, 12),
        (2, 3, 4, 5, 6, 7),  # speed -> ports, shaft, angle, pump, hysteresis
        # angle and time only phase the ripples, a non-stiff forcing: left out of the Jacobian on
        # purpose (a W-method stays consistent with an inexact Jacobian), which saves two
        # derivative evaluations per frame
        (),
        (4, 6),
        (4, 7),
        (),
        (2, 3, 9, 10, 11),  # valve-side pressure a -> valve flows (droop), line a
        (2, 9, 10),
        (2, 3, 9, 11, 12),
        (3, 11, 12),
    ),
    state_lower_bounds=(
        -math.inf,
        -math.inf,
        -CAVITATION_FLOOR_PA,
        -CAVITATION_FLOOR_PA,
        -math.inf,
        -math.inf,
        -CAVITATION_FLOOR_PA,
        -1.0,
        -math.inf,
        -CAVITATION_FLOOR_PA,
        -math.inf,
        -CAVITATION_FLOOR_PA,
        -math.inf,
    ),
)
