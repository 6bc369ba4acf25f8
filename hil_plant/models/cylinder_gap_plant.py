"""Plant ``cylinder_gap``: the cylinder plant (Hancu 2005) with the gap library's effects switchable.

The nominal equations are those of ``hil_plant.rigs.cylinder.equations`` (eqs. 5-13, the built-in PID
of Fig. 6 included), reusing its component functions; the effects' physical forms are in
``hil_plant.models.effects``. With every effect parameter at its null value (the defaults) the
trajectory is the cylinder plant's.

States x: the cylinder plant's 0..7 (spool, position m, velocity m/s, p1, p2, ps Pa, PID integral,
PID filter), then::

    8  time_s    time, integrated exactly: the phase of the command ripple
    9  load_z    Bouc-Wen state of the load friction, -1..1

Effects (symbols of cylinder_plant and effects)::

    valve_dead_band        opening = dead_band(xs, x_db)            (spool overlap, fraction of stroke)
    friction_stiction      + (F_b - F_c) exp(-(v/v_str)^2) tanh(v/v_s)
    bulk_modulus           eps_eff(p) = r eps / (1 + eps x_air p_atm / p_abs^2) in both chambers and the
                           supply line
    valve_dynamics         tau_eff = r_tau tau
    supply_pressure_droop  QS_eff = r_Q QS: a worn pump delivers less, so ps sags under flow demand
    leakage_change         K1 = K1 + K1_gap (cross-piston), null leakage G x f_G
    drive_current_noise    U_eff = U + a sin(2 pi f t) + b cos(2 pi f t)   (percent of the command)
    load_friction          M y'' = ... - F_y z,  z' Bouc-Wen in y'

Not carried: line_dynamics (the rig's lines are lumped into V01, V02, as in the paper),
piston_ripple (the pump is a constant-flow source), load_valve_nonlinear (no loading valve).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from hil_plant.models.base import FloatArray, ModelParams, PlantModel
from hil_plant.models.cylinder import chamber_volumes, end_stop_force
from hil_plant.models.effects import air_stiffness_factor, bouc_wen_rate, current_ripple, stribeck_excess
from hil_plant.models.fluid import pressure_rate
from hil_plant.models.friction import friction_force
from hil_plant.models.relief import relief_flow
from hil_plant.models.valve import clip, dead_band, four_way_flows, supply_flow
from hil_plant.rigs.cylinder.equations import CYLINDER, PA_PER_BAR, CylinderParams, built_in_pid


@dataclass(frozen=True)
class CylinderGapParams(CylinderParams):
    """CylinderParams plus the effect parameters; every default is the effect's null value."""

    gap_dead_band_frac: float = 0.0
    gap_stiction_excess_N: float = 0.0
    gap_stribeck_speed_m_s: float = 0.01
    gap_air_fraction: float = 0.0
    gap_stiffness_ratio: float = 1.0
    gap_tau_ratio: float = 1.0
    gap_pump_flow_ratio: float = 1.0
    gap_cross_leak_m3_s_Pa: float = 0.0
    gap_null_leak_factor: float = 1.0
    gap_cmd_sin_pct: float = 0.0
    gap_cmd_cos_pct: float = 0.0
    gap_cmd_freq_Hz: float = 0.0
    gap_load_yield_N: float = 0.0
    gap_load_yield_travel_m: float = 2.0e-4
    gap_load_shape_n: float = 1.0
    gap_load_beta: float = 0.5

    BOUNDS: ClassVar[dict[str, tuple[float, float]]] = {
        **CylinderParams.BOUNDS,
        "gap_dead_band_frac": (0.0, 0.5),
        "gap_stiction_excess_N": (0.0, 1e5),
        "gap_stribeck_speed_m_s": (1e-6, 10.0),
        "gap_air_fraction": (0.0, 0.2),
        "gap_stiffness_ratio": (0.01, 10.0),
        "gap_tau_ratio": (0.01, 100.0),
        "gap_pump_flow_ratio": (0.0, 10.0),
        "gap_cross_leak_m3_s_Pa": (0.0, 1e-8),
        "gap_null_leak_factor": (0.0, 1e4),
        "gap_cmd_sin_pct": (-100.0, 100.0),
        "gap_cmd_cos_pct": (-100.0, 100.0),
        "gap_cmd_freq_Hz": (0.0, 500.0),
        "gap_load_yield_N": (0.0, 1e6),
        "gap_load_yield_travel_m": (1e-7, 1.0),
        "gap_load_shape_n": (0.5, 5.0),
        "gap_load_beta": (0.0, 1.0),
    }


_I = CylinderGapParams.index
_TAU, _QN, _DPN, _GLEAK = (
    _I("valve_tau_s"),
    _I("valve_rated_flow_m3_s"),
    _I("valve_rated_dp_Pa"),
    _I("valve_null_leak_m3_s_Pa"),
)
_A1, _A2, _STROKE, _V01, _V02 = _I("A1_m2"), _I("A2_m2"), _I("stroke_m"), _I("V01_m3"), _I("V02_m3")
_BETA, _K1, _VS, _QS = _I("bulk_modulus_Pa"), _I("K1_m3_s_Pa"), _I("supply_volume_m3"), _I("pump_flow_m3_s")
_CRACK, _OVERRIDE, _PT = _I("relief_crack_Pa"), _I("relief_override_Pa"), _I("p_tank_Pa")
_FC, _VISC, _VREG = _I("coulomb_N"), _I("viscous_Ns_m"), _I("friction_v_reg_m_s")
_KSTOP, _DSTOP, _WSTOP = _I("end_stop_stiffness_N_m"), _I("end_stop_damping_Ns_m"), _I("end_stop_width_m")
_DPLAM, _PCAV = _I("orifice_dp_lam_Pa"), _I("p_cavitation_Pa")
_PID_ON, _KP, _KI, _KD = (
    _I("pid_enabled"),
    _I("pid_kp_pct_per_mm"),
    _I("pid_ki_pct_per_mm_s"),
    _I("pid_kd_pct_s_per_mm"),
)
_TAU_D, _TT = _I("pid_deriv_tau_s"), _I("pid_tracking_s")
_G_DB, _G_STIC, _G_VSTR = _I("gap_dead_band_frac"), _I("gap_stiction_excess_N"), _I("gap_stribeck_speed_m_s")
_G_AIR, _G_KR, _G_TAUR = _I("gap_air_fraction"), _I("gap_stiffness_ratio"), _I("gap_tau_ratio")
_G_QR, _G_K1, _G_GL = _I("gap_pump_flow_ratio"), _I("gap_cross_leak_m3_s_Pa"), _I("gap_null_leak_factor")
_G_US, _G_UC, _G_UF = _I("gap_cmd_sin_pct"), _I("gap_cmd_cos_pct"), _I("gap_cmd_freq_Hz")
_G_FY, _G_XY, _G_N, _G_BW = (
    _I("gap_load_yield_N"),
    _I("gap_load_yield_travel_m"),
    _I("gap_load_shape_n"),
    _I("gap_load_beta"),
)


@njit(cache=True)
def cylinder_gap_derivative(x: FloatArray, u: FloatArray, p: FloatArray, dxdt: FloatArray) -> None:
    """dx/dt of the cylinder plant with the gap library's effects (module docstring)."""
    spool, y, v, p1, p2, ps = x[0], x[1], x[2], x[3], x[4], x[5]
    command_pct = u[0]
    if p[_PID_ON] > 0.5:
        command_pct, d_integral, d_filtered = built_in_pid(
            y, u[3], x[6], x[7], p[_KP], p[_KI], p[_KD], p[_TAU_D], p[_TT]
        )
        dxdt[6] = d_integral
        dxdt[7] = d_filtered
    else:
        dxdt[6] = 0.0
        dxdt[7] = 0.0
    command_pct += current_ripple(x[8], p[_G_US], p[_G_UC], p[_G_UF])
    dxdt[0] = (clip(command_pct, -100.0, 100.0) / 100.0 - spool) / (p[_TAU] * p[_G_TAUR])

    opening = clip(spool, -1.0, 1.0)
    if p[_G_DB] > 0.0:
        opening = dead_band(opening, p[_G_DB])
    coefficient = p[_QN] / math.sqrt(p[_DPN])
    q_a, q_b = four_way_flows(opening, coefficient, ps, p[_PT], p1, p2, p[_DPLAM])
    g_leak = p[_GLEAK] * p[_G_GL]
    leak_a = g_leak * (ps - p1) - g_leak * (p1 - p[_PT])
    leak_b = g_leak * (ps - p2) - g_leak * (p2 - p[_PT])
    q_from_supply = supply_flow(opening, coefficient, ps, p1, p2, p[_DPLAM]) + g_leak * (2.0 * ps - p1 - p2)
    cross_leak = (p[_K1] + p[_G_K1]) * (p1 - p2)
    vol_1, vol_2 = chamber_volumes(y, p[_V01], p[_V02], p[_A1], p[_A2], p[_STROKE])
    beta = p[_BETA] * p[_G_KR]
    beta_1 = beta * air_stiffness_factor(p1, p[_G_AIR], p[_BETA])
    beta_2 = beta * air_stiffness_factor(p2, p[_G_AIR], p[_BETA])
    beta_s = beta * air_stiffness_factor(ps, p[_G_AIR], p[_BETA])
    dxdt[3] = pressure_rate(beta_1 / vol_1, p1, p[_PCAV], q_a + leak_a - p[_A1] * v - cross_leak)
    dxdt[4] = pressure_rate(beta_2 / vol_2, p2, p[_PCAV], -q_b + leak_b + p[_A2] * v + cross_leak)
    pump = p[_QS] * p[_G_QR]
    q_relief = relief_flow(ps, p[_CRACK], p[_OVERRIDE], p[_QS])
    dxdt[5] = pressure_rate(beta_s / p[_VS], ps, p[_PCAV], pump - q_relief - q_from_supply)

    force = (
        p1 * p[_A1]
        - p2 * p[_A2]
        - friction_force(v, p[_FC], p[_VISC], p[_VREG], 0.0, 0.0)
        - stribeck_excess(v, p[_G_STIC], p[_G_VSTR], p[_VREG])
        - p[_G_FY] * x[9]
        - u[2]
        + end_stop_force(y, v, p[_STROKE], p[_KSTOP], p[_DSTOP], p[_WSTOP])
    )
    dxdt[1] = v
    dxdt[2] = force / u[1]
    dxdt[8] = 1.0
    dxdt[9] = bouc_wen_rate(x[9], v, p[_G_XY], p[_G_N], p[_G_BW]) if p[_G_FY] > 0.0 else 0.0


@njit(cache=True)
def cylinder_gap_outputs(x: FloatArray, u: FloatArray, p: FloatArray, y: FloatArray) -> None:
    """The cylinder plant's canonical readings (order of CYLINDER.output_names)."""
    y[0] = 100.0 * x[0]
    y[1] = x[3] / PA_PER_BAR
    y[2] = x[4] / PA_PER_BAR
    y[3] = x[5] / PA_PER_BAR
    y[4] = 1000.0 * x[1]
    y[5] = 1000.0 * x[2]


def prepare_state(x: FloatArray, p: FloatArray) -> None:
    """Window start: the load's hysteresis state follows the direction of motion."""
    x[9] = float(np.tanh(x[2] / 1.0e-3)) if p[_G_FY] > 0.0 else 0.0


def _initial_guess(params: ModelParams, u: FloatArray) -> FloatArray:
    assert isinstance(params, CylinderGapParams)
    nominal = CYLINDER.initial_guess(params, u)
    return np.concatenate([nominal, [0.0, 0.0]])


CYLINDER_GAP = PlantModel(
    name="cylinder_gap",
    paper="Hancu, Maties, Balan (2005), with the effects of hil_plant.models.effects",
    params_type=CylinderGapParams,
    state_names=(*CYLINDER.state_names, "time_s", "load_z"),
    state_scales=(*CYLINDER.state_scales, 1.0, 1.0),
    input_names=CYLINDER.input_names,
    input_defaults=CYLINDER.input_defaults,
    input_limits=CYLINDER.input_limits,
    output_names=CYLINDER.output_names,
    derivative=cylinder_gap_derivative,
    outputs=cylinder_gap_outputs,
    initial_guess=_initial_guess,
    steady_free=(*CYLINDER.steady_free, False, True),
    # the cylinder's pattern, the load's hysteresis state coupled to velocity, the time state (a
    # non-stiff phase) left out of the Jacobian on purpose
    jacobian_rows=(
        (0, 3, 4, 5),
        (0, 2, 3, 4, 6, 7),
        (1, 2, 3, 4, 9),
        (2, 3, 4, 5),
        (2, 3, 4, 5),
        (0, 3, 4, 5),
        (0, 6),
        (0, 6, 7),
        (),
        (2, 9),
    ),
    state_lower_bounds=(*CYLINDER.state_lower_bounds, -math.inf, -1.0),
)
