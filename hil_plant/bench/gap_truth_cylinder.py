"""The truth simulator of the blind benchmark's cylinder family: the FESTO TP511 rig (Hancu, Maties,
Balan 2005) written again, with each unmodelled effect in a formulation other than the diagnosis
library's, integrated by explicit RK4 at a finer step.

As for the hst truth (``hil_plant.bench.gap_truth``), it must not be the library run backwards. What
differs (library form in ``hil_plant.effects`` / ``hil_plant.rigs.cylinder.effects``):

===================== ================================================ ===============================
effect                truth                                            library
===================== ================================================ ===============================
valve_dead_band       overlapped lands with a radial clearance: port   dead zone on the spool
                      opening sqrt((|x|-x_ov)_+^2 + c^2) - c, and the  position
                      clearance's leakage across shut lands
friction_stiction     LuGre bristle state: sigma0 z + sigma1 z' + c v, Stribeck excess, no state
                      g(v) = F_c + F_x exp(-(v/v_s)^2)
bulk_modulus          adiabatic free air (n = 1.4), Merritt's mixture  isothermal air, hose ratio
                      law, and a gas-release stiffness loss at low p
valve_dynamics        a first-order pilot stage before the spool and   spool time-constant ratio,
                      a spool slew limit                               or a slew limit (apart)
leakage_change        a worn piston seal: laminar plus turbulent       laminar cross-port
                      cross-port flow                                  conductance
supply_pressure_droop a worn pump: volumetric losses grow with the     pump flow ratio (constant)
                      delivery pressure, Q = Q_s (1 - k p_s / p_crack)
                      or a supply hose, laminar and turbulent loss     or a turbulent line loss
                      R_l q + R_t q|q| (the ``line`` family)           R q|q| (apart)
                      or a bladder accumulator, isothermal gas, empty  or an accumulator, adiabatic
                      below its precharge (``accumulator``)            gas, no precharge (apart)
load_friction         Bouc-Wen n = 2, beta = 0.25 on the rod           Bouc-Wen n = 1 (Dahl)
drive_current_noise   50 Hz mains ripple on the command and its        one sinusoid
                      100 Hz harmonic
sensor_delay          whole-sample buffering and a first-order lag     pure fractional delay
sensor_bias_gain      offset, gain and a quadratic non-linearity       offset and gain
===================== ================================================ ===============================

Further laws of every effect (``gap_cases_cylinder.CYLINDER_LAWS``; the ``cylinder_laws`` family), each
its parameters drawn at random per case within the ranges given (at level 1; a case's level scales
the size), each differing from the library's form and from the table above:

======================================== ========================================== =====================
effect ~ law                             truth (ranges)                             differs in
======================================== ========================================== =====================
valve_dead_band ~ asymmetric_lap         overlap 1.2..2 % on one side, 0..0.4 of it symmetry
                                         on the other
valve_dead_band ~ soft_lap               rounded edges over w = 2..4 % of travel    shape: no flat band
friction_stiction ~ stribeck_exponent    F_x exp(-(|v|/v_s)^d), d = 0.4..0.75,      scaling, no state
                                         40..80 N, v_s = 5..20 mm/s
friction_stiction ~ asymmetric           50..90 N one way, 0..0.4 of it the other,  symmetry
                                         exponential decay
bulk_modulus ~ rod_side_air              free air 4..8 % in the rod side alone,     where: one chamber
                                         polytropic n = 1..1.4
bulk_modulus ~ hose_wall                 hose wall compliance C_h / (1 + p/p_h),    dependence on p
                                         0.7..1.8 x the bore side's oil at 30 bar
valve_dynamics ~ second_order            an underdamped pilot stage (15..30 Hz /    order, resonance
                                         level, zeta 0.25..0.5) before the spool
valve_dynamics ~ hysteresis              pilot hysteresis 0.5..1 % wide, lag 1..3   memory
                                         ms outside the band
leakage_change ~ turbulent_port_a        turbulent bore side to tank leak, 1.5..3   where and scaling
                                         e-5 m^3/s at 30 bar
leakage_change ~ power_seal              piston seal leak of exponent 0.55..0.85,   scaling (exponent)
                                         1.5..3e-5 m^3/s at 30 bar
supply_pressure_droop ~ power_limited    a power-controlled pump, corner 35..55 %   scaling: q = P/p
                                         of its delivery at the relief setting
supply_pressure_droop ~ relief_override  a soft relief spring: override + 8..18     the relief's law,
                                         bar, the full-flow pressure kept           linear in its flow
load_friction ~ maxwell_slip             three elasto-plastic elements, 40..80 N,   three elements
                                         middle yield travel 0.1..0.5 mm
load_friction ~ pressure_loaded          Bouc-Wen n = 2, yield force 40..80 N at 40 dependence on p
                                         bar of chamber pressures (their sum)
drive_current_noise ~ chopper            triangle (dither) ripple 2..3.5 % at 30..80 shape, frequency
                                         Hz
drive_current_noise ~ proportional       a ripple of 15..30 % of the command at 50  amplitude follows
                                         or 60 Hz                                   the drive
sensor_delay ~ lag                       first-order lags: velocity 4..10 ms, p_b   dynamics: a lag
                                         2..6 ms
sensor_delay ~ position_delay            delays of 4..10 ms on position and p_b     where
sensor_bias_gain ~ saturating            p_b: tanh(c p)/c, c = 1/120..1/60 per bar, shape
                                         offset 0.3..1 bar
sensor_bias_gain ~ position_scale        position gain 1 +- 2..5 %, offset +-0.3..1 where: the position
                                         mm
======================================== ========================================== =====================

The nominal part is written independently (Hancu 2005 eqs. 5-13): the orifice regularised as
dp / (dp^2 + d^2)^(1/4) with d = 0.3 bar (the library: a laminar blend below 0.1 bar), the relief
valve a smoothed ramp of its own, the Coulomb friction v / sqrt(v^2 + v_r^2) (the library: tanh),
end stops as a one-sided stiff spring. Inputs (the valve command in %, the load force in N) are tables
at 10 kHz, interpolated linearly; the load mass is a constant of the run.

States (index: name, unit): 0 pilot command (%), 1 spool (fraction), 2 position (m), 3 velocity
(m/s), 4 p1 and 5 p2 (bore and rod side, Pa gauge), 6 supply pressure (Pa), 7 the LuGre bristle
deflection (m), 8 the load's Bouc-Wen state (-1..1), 9 the second-order pilot's speed (%/s), 10-12
the Maxwell-slip elements (-1..1).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from hil_plant.bench.gap_truth import (
    SLIP_ANGLES,
    SLIP_SHARES,
    TABLE_STEP_S,
    _drive_ripple,
    _g,
    _hysteresis_rate,
    _interp,
    _lapped_opening,
    _power_flow,
    _power_limited_flow,
    _slip_rate,
    _stiffness,
    _stribeck_excess,
    _with_hose,
)
from hil_plant.models.base import FloatArray

FINE_STEP_S = 5.0e-6
N_STATES = 13
SLIP_STATES = (10, 11, 12)
#: the readings the cylinder rig logs, and what its transducers add: (noise sigma, quantisation step)
TRANSDUCERS = {
    "spool_pos_pct": (0.05, 0.01),
    "p_a_bar": (0.03, 100.0 / 65536),
    "p_b_bar": (0.03, 100.0 / 65536),
    "p_supply_bar": (0.03, 100.0 / 65536),
    "position_mm": (0.005, 0.001),
    "velocity_mm_s": (0.4, 0.05),
}


@dataclass(frozen=True)
class CylinderTruthParams:
    """Physical parameters of the truth cylinder rig (SI units; the shipped config's values)."""

    tau: float = 2.3e-3
    Qn: float = 10.0 / 60000.0
    dpn: float = 35.0e5
    g_null: float = 1.0e-13
    A1: float = 200.0e-6
    A2: float = 78.0e-6
    stroke: float = 0.200
    V01: float = 80.0e-6
    V02: float = 80.0e-6
    beta: float = 1.5e9
    Vs: float = 0.1e-3
    Qs: float = 3.8 / 60000.0
    crack: float = 57.0e5
    override: float = 3.0e5
    Fc: float = 15.0
    visc: float = 150.0
    v_reg: float = 5.0e-3
    mass: float = 10.0
    # valve_dead_band: overlap and clearance, fractions of the spool's travel
    overlap: float = 0.0
    clearance: float = 0.003
    # friction_stiction: LuGre (off when the excess is 0)
    lugre_excess_N: float = 0.0
    lugre_stribeck_m_s: float = 0.01
    lugre_sigma0_N_m: float = 2.0e6
    lugre_sigma1_Ns_m: float = 2.0e3
    # bulk_modulus
    air_fraction: float = 0.0
    # valve_dynamics
    pilot_tau_s: float = 0.0
    spool_slew_1_s: float = 0.0  # spool fraction per second; 0: no limit
    # leakage_change: the piston seal's laminar conductance and the pressure where its flow doubles
    seal_leak_m3_s_Pa: float = 0.0
    seal_turbulent_Pa: float = 20.0e5
    # supply_pressure_droop: volumetric loss of a worn pump, fraction of Q_s at the cracking pressure
    pump_wear: float = 0.0
    # drive_current_noise: mains ripple on the valve command, %
    mains_pct: float = 0.0
    mains_hz: float = 50.0
    # load_friction: Bouc-Wen yield force and the travel before it slides
    load_yield_N: float = 0.0
    load_yield_travel_m: float = 3.0e-4
    # supply_pressure_droop, line: a hose between the pump's node (where ps is read) and the valve's
    # P port, with a laminar and a turbulent loss: ps - p_P = R_l q + R_t q |q|
    line_laminar_Pa_s_m3: float = 0.0
    line_turbulent_Pa_s2_m6: float = 0.0
    # supply_pressure_droop, accumulator: a bladder accumulator on the pump's node, its gas
    # isothermal (V = V_0 p_0 / p), the bladder empty below its precharge p_0
    accumulator_gas_m3: float = 0.0
    accumulator_precharge_Pa: float = 30.0e5
    # ---- the laws of the ``cylinder_laws`` family (``gap_cases_cylinder.CYLINDER_LAWS``; the second
    # table above), each off at its default
    # valve_dead_band ~ asymmetric_lap, ~ soft_lap: the negative side's overlap (< 0: the positive
    # side's), the width of rounded metering edges (fractions of the travel; 0: sharp)
    lap_negative: float = -1.0
    soft_lap: float = 0.0
    # friction_stiction ~ stribeck_exponent, ~ asymmetric: a static map's breakaway excess (0: none),
    # its Stribeck speed and decay exponent, and its excess retracting (< 0: the extending one)
    stribeck_excess_N: float = 0.0
    stribeck_speed_m_s: float = 0.01
    stribeck_exponent: float = 1.0
    stribeck_excess_reverse_N: float = -1.0
    # bulk_modulus ~ rod_side_air: free air in the rod-side chamber alone, and its polytropic
    # exponent; ~ hose_wall: the chambers' hoses' wall compliance at zero gauge pressure (m^3/Pa) and
    # the pressure at which it halves
    air_rod_fraction: float = 0.0
    air_exponent: float = 1.4
    hose_compliance_m3_Pa: float = 0.0
    hose_stiffening_Pa: float = 30.0e5
    # valve_dynamics ~ second_order: an underdamped pilot stage before the first-order spool (its
    # natural frequency, rad/s; 0: none) and damping; ~ hysteresis: the pilot's magnetic
    # hysteresis, its full width (%) and lag outside it
    spool_wn_rad_s: float = 0.0
    spool_zeta: float = 0.5
    hysteresis_pct: float = 0.0
    hysteresis_tau_s: float = 2.0e-3
    # leakage_change ~ turbulent_port_a: a turbulent leak from the bore side to tank; ~ power_seal:
    # a piston seal's leak of exponent seal_exponent; each the flow at leak_match_Pa (0: none)
    port_a_leak_m3_s: float = 0.0
    seal_power_m3_s: float = 0.0
    seal_exponent: float = 0.7
    leak_match_Pa: float = 30.0e5
    # supply_pressure_droop ~ power_limited: a power-controlled pump's corner power (0: none)
    # (~ relief_override changes the relief valve's own crack and override)
    pump_power_W: float = 0.0
    # drive_current_noise ~ chopper, ~ proportional: a triangle ripple (%, Hz), a ripple of a share
    # of the command (its frequency)
    chopper_pct: float = 0.0
    chopper_hz: float = 90.0
    ripple_fraction: float = 0.0
    ripple_hz: float = 60.0
    # load_friction ~ maxwell_slip: three elasto-plastic elements, their total yield force (0: none)
    # and the middle one's yield travel; ~ pressure_loaded: a seal's yield force growing with the
    # chambers' pressures, N/Pa
    slip_yield_N: float = 0.0
    slip_travel_m: float = 3.0e-4
    load_yield_per_Pa: float = 0.0


def _array(p: CylinderTruthParams) -> FloatArray:
    return np.array([float(v) for v in dataclasses.astuple(p)], dtype=np.float64)


_F = {f.name: i for i, f in enumerate(dataclasses.fields(CylinderTruthParams))}
(
    TAU,
    QN,
    DPN,
    GNULL,
    A1,
    A2,
    STROKE,
    V01,
    V02,
    BETA,
    VS,
    QS,
    CRACK,
    OVERRIDE,
    FC,
    VISC,
    VREG,
    MASS,
    OVL,
    CLR,
    LUG,
    LUGV,
    LUGS0,
    LUGS1,
    AIR,
    PILOT,
    SLEW,
    SEAL,
    SEALT,
    WEAR,
    MAINS,
    MAINSHZ,
    LOADY,
    LOADX,
    LINEL,
    LINET,
    ACCV,
    ACCP,
    LAPN,
    SOFT,
    SEXC,
    SSPD,
    SEXP,
    SREV,
    AIRB,
    AIRN,
    HOSEC,
    HOSEP,
    SPWN,
    SPZETA,
    HYST,
    HYSTT,
    PORTA,
    SEALP,
    SEALN,
    LEAKM,
    PPOW,
    CHOP,
    CHOPHZ,
    RIPF,
    RIPHZ,
    SLIP,
    SLIPX,
    LOADP,
) = range(len(_F))
assert len(_F) == 64


@njit(cache=True)
def _relief(ps: float, crack: float, override: float, rated: float) -> float:
    """A direct relief valve: a ramp from cracking to full flow at crack + override, its corner
    rounded over a tenth of the override by a hyperbola (its own smoothing, not the library's
    softplus)."""
    rise = ps - crack
    w = 0.1 * override
    return 0.5 * (rise + math.sqrt(rise * rise + w * w)) * rated / override


@njit(cache=True)
def _line_port_pressure(
    p_pump_Pa: float, gain: float, p_fed_Pa: float, laminar_Pa_s_m3: float, turbulent_Pa_s2_m6: float
) -> float:
    """The valve's P-port pressure behind a supply hose: the hose's loss R_l q + R_t q|q| in series
    with the metering edge q = gain sqrt(p_P - p_fed), solved in closed form for q (the quadratic
    (1/gain^2 + R_t) q^2 + R_l q = p_pump - p_fed, its stable root), either way round."""
    if (laminar_Pa_s_m3 <= 0.0 and turbulent_Pa_s2_m6 <= 0.0) or gain <= 0.0:
        return p_pump_Pa
    drop = p_pump_Pa - p_fed_Pa
    a = 1.0 / (gain * gain) + turbulent_Pa_s2_m6
    root = math.sqrt(laminar_Pa_s_m3 * laminar_Pa_s_m3 + 4.0 * a * abs(drop))
    q = 2.0 * abs(drop) / (laminar_Pa_s_m3 + root)
    q = q if drop >= 0.0 else -q
    return p_pump_Pa - laminar_Pa_s_m3 * q - turbulent_Pa_s2_m6 * q * abs(q)


@njit(cache=True)
def cylinder_truth_derivative(
    t: float, x: FloatArray, p: FloatArray, command: FloatArray, force: FloatArray, dx: FloatArray
) -> None:
    """dx/dt of the truth cylinder (module docstring)."""
    u = _interp(command, t)
    if p[MAINS] > 0.0:
        w = 2.0 * math.pi * p[MAINSHZ] * t
        u += p[MAINS] * (math.sin(w) + 0.3 * math.sin(2.0 * w + 1.1))
    if p[CHOP] > 0.0 or p[RIPF] > 0.0:
        u += _drive_ripple(t, u, p[CHOP], p[CHOPHZ], p[RIPF], p[RIPHZ])
    u = max(-100.0, min(100.0, u))
    dx[9] = 0.0
    if p[PILOT] > 0.0:
        dx[0] = (u - x[0]) / p[PILOT]
        drive = x[0]
    elif p[HYST] > 0.0:
        dx[0] = _hysteresis_rate(u, x[0], 0.5 * p[HYST], p[HYSTT])
        drive = x[0]
    elif p[SPWN] > 0.0:
        # an underdamped pilot stage (second order: x[0] its position, x[9] its speed) drives the spool
        dx[0] = x[9]
        dx[9] = p[SPWN] * p[SPWN] * (u - x[0]) - 2.0 * p[SPZETA] * p[SPWN] * x[9]
        drive = x[0]
    else:
        dx[0] = 0.0
        drive = u
    rate = (drive / 100.0 - x[1]) / p[TAU]
    if p[SLEW] > 0.0:
        rate = max(-p[SLEW], min(p[SLEW], rate))
    dx[1] = rate

    spool = max(-1.0, min(1.0, x[1]))
    y, v, p1, p2, p_pump = x[2], x[3], x[4], x[5], x[6]
    opening = _lapped_opening(spool, p[OVL], p[LAPN], p[CLR], p[SOFT])
    kv = p[QN] / math.sqrt(p[DPN])
    p_port = _line_port_pressure(p_pump, kv * abs(opening), p1 if opening >= 0.0 else p2, p[LINEL], p[LINET])
    if opening >= 0.0:
        q_a = kv * opening * _g(p_port - p1)
        q_b = kv * opening * _g(p2)  # B to tank
        q_sup = kv * opening * _g(p_port - p1)
    else:
        q_a = kv * opening * _g(p1)  # A to tank (negative: out of A)
        q_b = kv * opening * _g(p_port - p2)  # supply into B (negative opening: q_b < 0 means into B)
        q_sup = -q_b
    if p[OVL] > 0.0:
        # the clearance of the overlapped lands leaks a little even when the ports are shut
        q_lap = kv * p[CLR] * 0.05
        q_a += q_lap * (_g(p_port - p1) - _g(p1))
        q_b += q_lap * (_g(p2) - _g(p_port - p2))
        q_sup += q_lap * (_g(p_port - p1) + _g(p_port - p2))
    # laminar null leakage P -> port and port -> T on every land
    g_null = p[GNULL]
    leak_a = g_null * (p_port - p1) - g_null * p1
    leak_b = g_null * (p_port - p2) - g_null * p2
    q_sup += g_null * (2.0 * p_port - p1 - p2)
    seal = 0.0
    if p[SEAL] > 0.0:
        dp = p1 - p2
        seal = p[SEAL] * dp * (1.0 + abs(dp) / p[SEALT])
    if p[SEALP] > 0.0:
        seal += _power_flow(p1 - p2, p[SEALP] / p[LEAKM], p[LEAKM], p[SEALN], 1.0e5)
    out_a = seal
    if p[PORTA] > 0.0:
        out_a = seal + _power_flow(p1, p[PORTA] / p[LEAKM], p[LEAKM], 0.5, 1.0e5)
    vol_1 = p[V01] + p[A1] * min(max(y, 0.0), p[STROKE])
    vol_2 = p[V02] + p[A2] * (p[STROKE] - min(max(y, 0.0), p[STROKE]))
    air_2 = p[AIRB] if p[AIRB] > 0.0 else p[AIR]
    stiff_1 = _with_hose(_stiffness(p[BETA], p1, p[AIR], p[AIRN]) / vol_1, p1, p[HOSEC], p[HOSEP])
    stiff_2 = _with_hose(_stiffness(p[BETA], p2, air_2, p[AIRN]) / vol_2, p2, p[HOSEC], p[HOSEP])
    dx[4] = stiff_1 * (q_a + leak_a - p[A1] * v - out_a)
    # q_b counts flow out of B for a positive opening; a negative opening feeds B (q_b < 0)
    dx[5] = stiff_2 * (-q_b + leak_b + p[A2] * v + seal)
    pump = p[QS] * (1.0 - p[WEAR] * max(p_pump, 0.0) / p[CRACK])
    if p[PPOW] > 0.0:
        pump = _power_limited_flow(p_pump, p[PPOW], pump)
    node = _stiffness(p[BETA], p_pump, p[AIR]) / p[VS]
    if p[ACCV] > 0.0 and p_pump > p[ACCP]:
        # the gas's compliance -dV/dp = V_0 p_0 / p^2 (absolute) beside the oil's
        p_abs = p_pump + 1.0e5
        node = 1.0 / (1.0 / node + p[ACCV] * (p[ACCP] + 1.0e5) / (p_abs * p_abs))
    dx[6] = node * (pump - _relief(p_pump, p[CRACK], p[OVERRIDE], p[QS]) - q_sup)

    if p[LUG] > 0.0:
        z = x[7]
        g = p[FC] + p[LUG] * math.exp(-((v / p[LUGV]) ** 2))
        dz = v - p[LUGS0] * abs(v) * z / g
        dx[7] = dz
        friction = p[LUGS0] * z + p[LUGS1] * dz + p[VISC] * v
    else:
        dx[7] = 0.0
        friction = p[FC] * v / math.sqrt(v * v + p[VREG] * p[VREG]) + p[VISC] * v
        if p[SEXC] > 0.0 or p[SREV] > 0.0:
            excess = _stribeck_excess(v, p[SEXC], p[SREV], p[SSPD], p[SEXP])
            friction += excess * v / math.sqrt(v * v + p[VREG] * p[VREG])
    load = 0.0
    if p[LOADY] > 0.0 or p[LOADP] > 0.0:
        zl = x[8]
        sign = 1.0 if v * zl >= 0.0 else -1.0
        dx[8] = v / p[LOADX] * (1.0 - (0.25 * sign + 0.75) * zl * zl)
        yield_N = p[LOADY]
        if p[LOADP] > 0.0:
            # a seal whose contact force grows with the pressures it seals
            yield_N += p[LOADP] * (max(p1, 0.0) + max(p2, 0.0))
        load = yield_N * zl
    else:
        dx[8] = 0.0
    for k in range(3):
        dx[SLIP_STATES[k]] = 0.0
    if p[SLIP] > 0.0:
        for k in range(3):
            z_k = x[SLIP_STATES[k]]
            dx[SLIP_STATES[k]] = _slip_rate(v, z_k, p[SLIPX] * SLIP_ANGLES[k])
            load += p[SLIP] * SLIP_SHARES[k] * z_k
    stop = 0.0
    if y < 0.0:
        stop = -1.0e8 * y - 5.0e4 * v
    elif y > p[STROKE]:
        stop = -1.0e8 * (y - p[STROKE]) - 5.0e4 * v
    dx[2] = v
    dx[3] = (p1 * p[A1] - p2 * p[A2] - friction - load - _interp(force, t) + stop) / p[MASS]


@njit(cache=True)
def _rk4_run(
    x0: FloatArray,
    p: FloatArray,
    command: FloatArray,
    force: FloatArray,
    n_out: int,
    out_every: int,
    h: float,
    states: FloatArray,
) -> int:
    x = x0.copy()
    n = x.shape[0]
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    t = 0.0
    for k in range(n_out):
        states[k, :] = x
        for _ in range(out_every):
            cylinder_truth_derivative(t, x, p, command, force, k1)
            for i in range(n):
                tmp[i] = x[i] + 0.5 * h * k1[i]
            cylinder_truth_derivative(t + 0.5 * h, tmp, p, command, force, k2)
            for i in range(n):
                tmp[i] = x[i] + 0.5 * h * k2[i]
            cylinder_truth_derivative(t + 0.5 * h, tmp, p, command, force, k3)
            for i in range(n):
                tmp[i] = x[i] + h * k3[i]
            cylinder_truth_derivative(t + h, tmp, p, command, force, k4)
            for i in range(n):
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            # the oil cannot hold tension: pressures stay above -0.9 bar gauge
            for i in (4, 5, 6):
                if x[i] < -0.9e5:
                    x[i] = -0.9e5
            t += h
        for i in range(n):
            if not math.isfinite(x[i]):
                return k
    return n_out


#: How a recording starts: the rig held at rest with the valve shut and the supply at its relief
#: setting ("settled"); at the drive enable, the chambers not yet balanced ("rest": both at a third
#: of the supply, the piston still); or mid-motion (the first command applied before logging).
STARTS = ("settled", "rest", "moving")
MOVING_LEAD_S = 0.08


def initial_state(params: CylinderTruthParams, position_m: float, command_pct: float) -> FloatArray:
    x = np.zeros(N_STATES)
    x[0] = command_pct
    x[1] = command_pct / 100.0
    x[2] = position_m
    x[4] = x[5] = params.crack / 3.0
    x[6] = params.crack
    return x


def simulate_cylinder_truth(
    params: CylinderTruthParams,
    command_pct: FloatArray,
    force_N: FloatArray,
    duration_s: float,
    start: str = "settled",
    position_m: float = 0.1,
    settle_s: float = 1.0,
) -> FloatArray:
    """The 10 kHz states of a run (inputs at 10 kHz), started as ``start`` says (``STARTS``)."""
    p = _array(params)
    out_every = round(TABLE_STEP_S / FINE_STEP_S)

    def hold(x0: FloatArray, command: float, seconds: float) -> FloatArray:
        n = round(seconds / TABLE_STEP_S)
        buffer = np.zeros((n, N_STATES))
        done = _rk4_run(
            x0,
            p,
            np.full(n + 2, command),
            np.full(n + 2, float(force_N[0])),
            n,
            out_every,
            FINE_STEP_S,
            buffer,
        )
        if done < n:
            raise RuntimeError("cylinder truth diverged before the run started")
        return buffer[-1].copy()

    if start == "settled":
        x_start = hold(initial_state(params, position_m, 0.0), 0.0, settle_s)
    elif start == "rest":
        x_start = initial_state(params, position_m, float(command_pct[0]))
    elif start == "moving":
        x = hold(initial_state(params, position_m, 0.0), 0.0, settle_s)
        x_start = hold(x, float(command_pct[0]), MOVING_LEAD_S)
    else:
        raise ValueError(f"start must be one of {STARTS}, not {start!r}")
    n_out = round(duration_s / TABLE_STEP_S) + 1
    states = np.zeros((n_out, N_STATES))
    done = _rk4_run(x_start, p, command_pct, force_N, n_out, out_every, FINE_STEP_S, states)
    if done < n_out:
        raise RuntimeError(f"cylinder truth diverged at t = {done * TABLE_STEP_S:.4f} s")
    return states


def cylinder_readings(states: FloatArray) -> dict[str, FloatArray]:
    """The physical signals at 10 kHz, under the cylinder rig's reading names (before the sensors)."""
    return {
        "spool_pos_pct": 100.0 * states[:, 1],
        "p_a_bar": states[:, 4] / 1e5,
        "p_b_bar": states[:, 5] / 1e5,
        "p_supply_bar": states[:, 6] / 1e5,
        "position_mm": 1000.0 * states[:, 2],
        "velocity_mm_s": 1000.0 * states[:, 3],
    }


def _fast_moves(command: FloatArray, duration_s: float, rng: np.random.Generator) -> None:
    """One fast move out and back every 4 s or so, at a random time and in a random direction:
    30-60 % for 20-50 ms, then as long the other way (the metering edge that lets the bore side out
    limits a return as the one that lets it in limits a move out). The valve then asks for more than
    the pump delivers and the supply sags below its relief, the one time a pump's delivery shows: at
    the 2-5 % of the steps the relief valve passes what the cylinder does not take, and a worn pump
    reads as a lower relief setting."""
    n = command.size
    for _ in range(max(1, round(duration_s / 4.0))):
        level = rng.uniform(30.0, 60.0) * (1.0 if rng.uniform() < 0.5 else -1.0)
        out = max(1, int(rng.uniform(0.02, 0.05) / TABLE_STEP_S))
        k = int(rng.uniform(0.1, 0.9) * max(n - 2 * out, 1))
        command[k : k + out] = level
        command[k + out : k + 2 * out] = -level


def cylinder_excitation(
    kind: str, duration_s: float, rng: np.random.Generator
) -> tuple[FloatArray, FloatArray]:
    """A valve command (%) and a load force (N) at 10 kHz, drawn at random: zero-mean command steps
    between random levels with fast moves among them (``_fast_moves``), a sweep through zero, or
    steps with load-force steps on top. Every command has about zero mean, but a zero-mean command
    is not zero travel: over a 12 s step run the piston drifts toward full extension, and some runs
    reach the end stop."""
    n = round(duration_s / TABLE_STEP_S) + 2
    t = np.arange(n) * TABLE_STEP_S
    force = np.zeros(n)
    if kind in ("steps", "load_steps"):
        command = np.zeros(n)
        k = 0
        amplitude = rng.uniform(2.0, 5.0)
        while k < n:
            hold = int(rng.uniform(0.12, 0.5) / TABLE_STEP_S)
            command[k : k + hold] = rng.uniform(-amplitude, amplitude)
            k += hold
        command -= np.mean(command)
        _fast_moves(command, duration_s, rng)
        if kind == "load_steps":
            k = 0
            while k < n:
                hold = int(rng.uniform(0.4, 1.2) / TABLE_STEP_S)
                force[k : k + hold] = rng.uniform(-150.0, 150.0)
                k += hold
    elif kind == "sweep":
        amplitude = rng.uniform(1.5, 3.5)
        f0, f1 = rng.uniform(0.3, 0.8), rng.uniform(3.0, 8.0)
        phase = 2.0 * math.pi * (f0 * t + 0.5 * (f1 - f0) / t[-1] * t * t)
        command = amplitude * np.sin(phase)
    else:
        raise ValueError(f"excitation must be steps, load_steps or sweep, not {kind!r}")
    return command, force
