"""The truth simulator of the blind benchmark: the hst rig written again, with each unmodelled effect in
a formulation other than the diagnosis library's, integrated by another method at a finer step.

It must not be the library run backwards, or the benchmark would only test that a fit can invert its
own model. What differs (library form in its module of ``hil_plant.effects``):

===================== ================================================ ===============================
effect                truth                                            library
===================== ================================================ ===============================
valve_dead_band       spool overlap with a radial clearance: port      dead zone on the spool
                      opening sqrt((|x|-x_ov)_+^2 + c^2) - c           position
friction_stiction     LuGre: bristle state, sigma0 z + sigma1 z' +     Stribeck curve, no state
                      sigma2 w, Stribeck g(w)
load_valve_nonlinear  Q = dp/Rpl (1 - exp(-dp/p_knee)): a poppet       cracking offset (softplus),
                      whose opening grows with pressure                or a poppet lift proportional
                                                                       to dp up to a smooth stop
piston_ripple         kinematic sum over 9 pistons of the active       one cosine at 18 per rev
                      pistons' sin(theta_i)_+ (all harmonics)
bulk_modulus          adiabatic air (n = 1.4) with the Merritt mixing  isothermal air
                      law, and hoses
line_dynamics         two lumped segments per line (a mid volume)      one segment
valve_dynamics        a first-order pilot stage before the spool and   spool wn / zeta ratios
                      a spool rate limit
sensor_delay          whole-sample buffering delay and a 1st-order     pure fractional delay
                      anti-alias lag per channel
sensor_bias_gain      offset, gain and 0.5 % quadratic non-linearity   offset and gain
supply_pressure_droop pressure-compensated pump with an accumulator:   static droop
                      a supply pressure state
leakage_change        laminar plus turbulent clearance flow            laminar factor
drive_current_noise   50 Hz mains ripple, its 100 Hz harmonic and      one sinusoid
                      band-limited random current noise
load_friction         Bouc-Wen n = 2, beta = 0.25 on the pump shaft    Bouc-Wen n, beta fitted (Dahl)
===================== ================================================ ===============================

Other physical families of the same effects (``Hidden.form`` in ``hil_plant.bench.gap_cases``; the
``hst_forms`` case family), each written otherwise than the library's form of that family:

===================== ================================================ ===============================
effect ~ form         truth                                            library
===================== ================================================ ===============================
load_valve_nonlinear  a throttle from laminar to turbulent flow:       (1 - a) dp/Rpl + a sqrt(p_m)
~orifice              Q = dp/Rpl sqrt((p_m + p_t) / (|dp| + p_t))      g(dp)/Rpl, a and p_m fitted
load_valve_nonlinear  a spring-loaded poppet: lift (|dp| - p_c)_+      softplus(dp - p_c) / Rpl
~cracking             (hyperbolic corner), Q = lift sqrt(|dp|) scaled
                      to dp/Rpl at p_m
supply_pressure_droop a supply hose: inertance, turbulent and          static R q|q| in series
~line                 laminar loss, a volume at the valve's P port
supply_pressure_droop a fixed pump of limited flow, relieved at the    accumulator with a large
~pump_limited         set pressure, feeding a small volume             stiffness, refilled by the pump
bulk_modulus          isothermal air (n = 1) with the Merritt mixing   isothermal air (its own
~isothermal           law, the oil's gas release and hoses             compliance law)
friction_stiction     a static map: exponential Stribeck decay         Gaussian Stribeck decay
~static               (T_c + T_x exp(-|w|/w_s)) tanh(w/0.02)

Further laws of every effect (``gap_cases.LAWS``; the ``hst_laws`` case family), each its parameters
drawn at random per case within the ranges given (at level 1; a case's level, 0.6..1, scales the
size, not the shape), each differing from the library's form and from the two tables above:

===================================== ========================================== =====================
effect ~ law                          truth (ranges)                             differs in
===================================== ========================================== =====================
valve_dead_band ~ asymmetric_lap      overlap 1.5..2.5 mA on one side (drawn),   symmetry
                                      0..0.4 of it on the other
valve_dead_band ~ soft_lap            rounded metering edges: opening x^2/(2 w)  shape: no flat band
                                      below w = 2.5..4.5 mA, x - w/2 above
friction_stiction ~ stribeck_exponent T_x exp(-(|w|/w_s)^d), d = 0.4..0.75,      scaling (exponent)
                                      T_x = 4..6 N m, w_s = 1..3 rad/s
friction_stiction ~ asymmetric        T_x 4.5..7 N m in one direction, 0..0.4 of symmetry
                                      it in the other, exponential decay
load_valve_nonlinear ~ power_law      Q = G dp ((dp^2 + p_l^2)/(p_m^2 + p_l^2))  scaling (exponent)
                                      ^((n-1)/2), n = 0.55..0.8, p_m = 5..20 bar
load_valve_nonlinear ~ flow_force     flow forces close the valve: G dp (1 +     shape: falling gain
                                      p_m/p_f)/(1 + |dp|/p_f), p_f = 10..30 bar
piston_ripple ~ worn_piston           one piston 30..70 % short of its stroke:   once per rev, not 18
                                      -a (pi/9) sin(theta + phi)_+
piston_ripple ~ pump_unit             the loading pump's kinematic ripple, 5 or  where: the pump
                                      7 pistons, 3..6 x its size
bulk_modulus ~ inlet_air              free air 3..6 % in the motor inlet port    where: one port
                                      alone, polytropic n = 1..1.4
bulk_modulus ~ hose_wall              hose wall compliance in series, C_h / (1   dependence on p
                                      + p/p_h), 3..8 x the port's oil at 50 bar,
                                      p_h = 30..80 bar
line_dynamics ~ inlet_line            inertance 4..8e8 kg/m^4 in the inlet line, where: one line
                                      the return line 0.03..0.15 of it
line_dynamics ~ turbulent             3..6e8 kg/m^4, loss turbulent, 2..5 bar at scaling of the loss
                                      2e-4 m^3/s, small laminar part
valve_dynamics ~ first_order          a single-stage spool: first-order lag      dynamics' order
                                      tau = 6..12 ms, no second-order stage
valve_dynamics ~ hysteresis           torque-motor hysteresis 0.8..1.6 mA wide,  memory, not bandwidth
                                      lag 1..3 ms outside the band
sensor_delay ~ lag                    first-order lags: speed 4..10 ms, flow     dynamics: a lag
                                      3..8 ms
sensor_delay ~ pressure_delay         delays of 4..10 ms on p_motor_out and      where: other
                                      p_pump                                     transducers
sensor_bias_gain ~ speed_scale        speed transducer gain 1 +- 3..6 %, offset  where: the speed
                                      +-0.5..1.5 rad/s
sensor_bias_gain ~ saturating         p_motor_in: tanh(c p)/c, c = 1/250..1/120  shape: a non-
                                      per bar, offset 0.5..1.5 bar               linearity
supply_pressure_droop ~ power_limited a power-controlled pump, corner 0.9..1.2   scaling: q = P/p
                                      kW (/ level), relieved at the set pressure
supply_pressure_droop ~ filter_bypass a pressure filter: laminar 6..15 bar at    shape: laminar, then
                                      2e-4 m^3/s, its bypass cracking at 0.5..0.9 capped by a bypass
                                      of that
leakage_change ~ turbulent_port_a     a turbulent leak from the inlet port to    where and scaling
                                      the case, 3..6 x the case leak at 50 bar
leakage_change ~ case_drain_power     both ports' case leaks grow by a flow of   where and exponent
                                      exponent 0.55..0.85, 2..5 x at 50 bar
drive_current_noise ~ chopper         a triangle ripple 0.4..0.8 mA at 60..140   shape, frequency
                                      Hz (a switching driver)
drive_current_noise ~ proportional    a ripple of 6..12 % of the current at 50   amplitude follows
                                      or 60 Hz                                   the drive
load_friction ~ maxwell_slip          three elasto-plastic elements (shares      three elements, sharp
                                      0.5/0.3/0.2, yield angles 0.3/1/3 x        knee
                                      0.03..0.12 rad), 2.5..4.5 N m in all
load_friction ~ pressure_loaded       Bouc-Wen n = 2 whose yield torque is the   dependence on p
                                      pump line's pressure x 2.5..4.5 N m/30 bar
===================================== ========================================== =====================

The nominal part is also written independently (Dasgupta 2006 eqs. 3.1-3.8): a different orifice
regularisation (dp / (dp^2 + d^2)^(1/4)), a different low-pressure stiffness law, Coulomb friction
as tanh over 0.02 rad/s. Integration: classical explicit Runge-Kutta 4 at 5 us (200 steps per 1 ms
frame), inputs interpolated linearly between their 10 kHz samples; ``reference_check`` compares it
with scipy's Radau on the same equations. Sensors: white noise and the quantisation of real
transducers (pressure 0.05 bar noise and 16-bit over 0..250 bar, speed 0.1 rad/s, flow 0.02 l/min,
a 4096-count encoder).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from hil_plant.models.base import FloatArray

FINE_STEP_S = 5.0e-6
TABLE_STEP_S = 1.0e-4  # inputs and sensor dynamics at 10 kHz
N_STATES = 23
PISTONS = 9


@dataclass(frozen=True)
class TruthParams:
    """Physical parameters of the truth rig (SI units; hst nominal values by default)."""

    kf: float = 1.04e-8
    wn: float = 2.0 * math.pi * 100.0
    zeta: float = 0.7
    rated_mA: float = 15.0
    Psup: float = 100.0e5
    Pbp: float = 10.0e5
    Rlkg: float = 1.5e12
    Ripl: float = 3.2e12
    Rl: float = 0.01146
    Tst: float = 2.5
    J: float = 0.014
    Dm: float = 1.68e-6
    Dp: float = 1.68e-6
    Kpm: float = 1.0e14
    Kpp: float = 1.0e14
    # valve_dead_band: overlap and clearance as spool travel in mA equivalent
    overlap_mA: float = 0.0
    clearance_mA: float = 0.05
    # friction_stiction: LuGre (off when static excess is 0)
    lugre_excess_Nm: float = 0.0
    lugre_stribeck_rad_s: float = 1.5
    lugre_sigma0_Nm_rad: float = 3000.0
    lugre_sigma1_Nms_rad: float = 2.0
    # load_valve_nonlinear
    knee_Pa: float = 0.0
    # piston_ripple: 1 = the kinematic ripple of 9 pistons
    ripple_scale: float = 0.0
    ripple_phase_rad: float = 0.3
    # bulk_modulus
    air_fraction: float = 0.0
    hose_ratio: float = 1.0
    # line_dynamics: total inertance of each line (two segments of half each)
    line_inertance: float = 0.0
    line_resistance: float = 6.0e8
    # valve_dynamics
    pilot_tau_s: float = 0.0
    spool_slew_mA_s: float = 0.0  # 0: no limit
    # supply_pressure_droop: pressure drop of the compensator at full pump flow, pump flow, accumulator
    comp_droop_Pa: float = 0.0
    pump_flow_m3_s: float = 2.4e-4
    accumulator_K_Nm5: float = 2.0e12
    # leakage_change
    leak_factor: float = 1.0
    leak_turbulent_Pa: float = 60.0e5  # the clearance flow doubles at this pressure drop
    # drive_current_noise: amplitudes of the mains line and of the random noise, mA
    mains_mA: float = 0.0
    mains_hz: float = 50.0
    noise_mA: float = 0.0
    # load_friction
    load_yield_Nm: float = 0.0
    load_yield_angle_rad: float = 0.08
    # outside the library on purpose (tests of the "unexplained" verdict): a jammed spool whose
    # travel stops at this opening, mA equivalent (0: free)
    spool_stop_mA: float = 0.0
    # outside the library too: a make-up (anti-cavitation) check valve from a charge line at this
    # gauge pressure into the pump line, which reverse rotation against the loading valve would
    # otherwise pull below atmosphere (0: none); its opening's resistance
    makeup_Pa: float = 0.0
    makeup_R_Nsm5: float = 2.0e8
    # load_valve_nonlinear ~ orifice: laminar-turbulent transition pressure (0: the linear law) and
    # the pressure drop at which the throttle passes what the linear law passes
    orifice_transition_Pa: float = 0.0
    orifice_match_Pa: float = 10.0e5
    # load_valve_nonlinear ~ cracking: a spring-loaded poppet's cracking pressure (0: none)
    crack_Pa: float = 0.0
    # supply_pressure_droop ~ line: the supply hose's turbulent loss (0: no hose), its laminar loss,
    # inertance, and the stiffness of the volume at the valve's P port
    supply_line_R_Pa_s2_m6: float = 0.0
    supply_line_laminar_Nsm5: float = 2.0e9
    supply_line_L_kg_m4: float = 2.0e8
    supply_port_K_Pa_m3: float = 1.5e14
    # supply_pressure_droop ~ pump_limited: the pump's flow (0: an ideal supply), the stiffness of the
    # volume it feeds and the relief valve's resistance above the set pressure
    pump_limit_m3_s: float = 0.0
    pump_volume_K_Pa_m3: float = 3.0e12
    relief_R_Nsm5: float = 5.0e8
    # bulk_modulus: the free air's polytropic exponent (1.4 adiabatic, 1 isothermal)
    air_exponent: float = 1.4
    # friction_stiction ~ static: breakaway excess of an exponential Stribeck map (0: none)
    stribeck_excess_Nm: float = 0.0
    stribeck_speed_rad_s: float = 2.0
    # ---- the laws of the ``hst_laws`` family (``gap_cases.LAWS``; the third table above), each off
    # at its default
    # valve_dead_band ~ asymmetric_lap: the overlap of the negative side (< 0: that of the positive
    # side); ~ soft_lap: the width of a rounded metering edge, mA (0: a sharp edge)
    lap_negative_mA: float = -1.0
    soft_lap_mA: float = 0.0
    # friction_stiction ~ stribeck_exponent, ~ asymmetric: the static map's decay exponent, and its
    # breakaway excess in reverse rotation (< 0: the forward one)
    stribeck_exponent: float = 1.0
    stribeck_excess_reverse_Nm: float = -1.0
    # load_valve_nonlinear ~ power_law: the flow's exponent in the drop (1: linear); ~ flow_force:
    # the drop at which flow forces halve the opening (0: none); both pass what the linear law
    # passes at load_match_Pa
    load_exponent: float = 1.0
    load_flow_force_Pa: float = 0.0
    load_match_Pa: float = 10.0e5
    # piston_ripple ~ worn_piston: the share of its stroke one of the motor's pistons fails to
    # deliver; ~ pump_unit: the loading pump's kinematic ripple (its piston count), relative
    worn_piston: float = 0.0
    pump_ripple_scale: float = 0.0
    pump_pistons: float = 7.0
    # bulk_modulus ~ inlet_air: free air in the motor's inlet port alone; ~ hose_wall: the motor
    # ports' hoses, their wall compliance at zero gauge pressure (m^3/Pa) and the pressure at which
    # it halves as the braid takes the load
    air_inlet_fraction: float = 0.0
    hose_compliance_m3_Pa: float = 0.0
    hose_stiffening_Pa: float = 50.0e5
    # line_dynamics ~ inlet_line: the return line's inertance and resistance relative to the inlet
    # line's; ~ turbulent: a turbulent loss in each line segment, Pa s^2/m^6 (0: laminar alone)
    line_return_ratio: float = 1.0
    line_turbulent_Pa_s2_m6: float = 0.0
    # valve_dynamics ~ first_order: a single-stage spool, a first-order lag in place of the second-
    # order spool (0: second order); ~ hysteresis: the torque motor's magnetic hysteresis, its full
    # width (mA) and the armature's lag outside it
    spool_tau_s: float = 0.0
    hysteresis_mA: float = 0.0
    hysteresis_tau_s: float = 2.0e-3
    # supply_pressure_droop ~ power_limited: a power-controlled pump, its corner power (0: none) and
    # its largest flow, relieved at the set pressure; ~ filter_bypass: a pressure filter, its laminar
    # resistance (0: none), its bypass valve's cracking drop and the volume at the valve's P port
    pump_power_W: float = 0.0
    pump_max_flow_m3_s: float = 3.0e-4
    filter_R_Pa_s_m3: float = 0.0
    filter_bypass_Pa: float = 5.0e5
    filter_volume_K_Pa_m3: float = 1.0e13
    # leakage_change ~ turbulent_port_a: a turbulent leak from the motor's inlet port to its case;
    # ~ case_drain_power: both ports' case leaks grown by a flow of exponent drain_exponent; each the
    # flow added at leak_match_Pa (0: none)
    port_a_leak_m3_s: float = 0.0
    drain_leak_m3_s: float = 0.0
    drain_exponent: float = 0.7
    leak_match_Pa: float = 50.0e5
    # drive_current_noise ~ chopper: a triangle ripple of a switching driver, mA and Hz;
    # ~ proportional: a ripple proportional to the current (a share of it) at its frequency
    chopper_mA: float = 0.0
    chopper_hz: float = 90.0
    ripple_fraction: float = 0.0
    ripple_hz: float = 60.0
    # load_friction ~ maxwell_slip: three elasto-plastic elements (``SLIP_SHARES``), their total
    # yield torque (0: none) and the middle one's yield angle; ~ pressure_loaded: a yield torque
    # growing with the pump line's pressure above the back pressure, N m/Pa
    slip_yield_Nm: float = 0.0
    slip_angle_rad: float = 0.05
    load_yield_per_Pa: float = 0.0


def _array(p: TruthParams) -> FloatArray:
    return np.array([float(v) for v in dataclasses.astuple(p)], dtype=np.float64)


_F = {f.name: i for i, f in enumerate(dataclasses.fields(TruthParams))}
(
    KF,
    WN,
    ZETA,
    RATED,
    PSUP,
    PBP,
    RLKG,
    RIPL,
    RL,
    TST,
    J,
    DM,
    DP,
    KPM,
    KPP,
    OVL,
    CLR,
    LUG,
    LUGV,
    LUGS0,
    LUGS1,
    KNEE,
    RIP,
    RIPPH,
    AIR,
    HOSE,
    LINEL,
    LINER,
    PILOT,
    SLEW,
    DROOP,
    QPUMP,
    KACC,
    LEAKF,
    LEAKT,
    MAINS,
    MAINSHZ,
    NOISE_MA,
    LOADY,
    LOADX,
    STOP,
    MAKEUP,
    MAKEUPR,
    OTRANS,
    OMATCH,
    CRACK,
    SLR,
    SLLAM,
    SLL,
    SPK,
    PLIM,
    PVK,
    RELR,
    AIRN,
    SEXC,
    SSPD,
    LAPN,
    SOFT,
    SEXP,
    SREV,
    LOADN,
    LOADFF,
    LOADM,
    WORN,
    PRIP,
    PPIST,
    AIRIN,
    HOSEC,
    HOSEP,
    LRET,
    LINET,
    SPTAU,
    HYST,
    HYSTT,
    PPOW,
    PMAXQ,
    FILTR,
    FILTBY,
    FILTK,
    PORTA,
    DRAIN,
    DRAINN,
    LEAKM,
    CHOP,
    CHOPHZ,
    RIPF,
    RIPHZ,
    SLIP,
    SLIPX,
    LOADP,
) = range(len(_F))
assert len(_F) == 90
#: the Maxwell-slip load's elements (``maxwell_slip``): (share of the yield torque, yield angle
#: relative to the middle element's)
SLIP_SHARES = np.array([0.5, 0.3, 0.2])
SLIP_ANGLES = np.array([0.3, 1.0, 3.0])
SLIP_STATES = (20, 21, 22)


@njit(cache=True)
def _g(dp: float) -> float:
    """Orifice law with its own regularisation: dp / (dp^2 + d^2)^(1/4), d = 0.3 bar."""
    d = 0.3e5
    return dp / (dp * dp + d * d) ** 0.25


@njit(cache=True)
def _stiffness(k: float, p: float, air: float, n: float = 1.4) -> float:
    """Bulk stiffness at gauge pressure p: free air (polytropic exponent n, Merritt's mixture law)
    and a low-pressure loss of stiffness as the oil releases dissolved gas."""
    p_abs = max(p + 1.0e5, 1.0e3)
    factor = p_abs * p_abs / (p_abs * p_abs + 0.3e5 * 0.3e5)
    if air > 0.0:
        beta = 1.5e9
        factor /= 1.0 + air * beta / (n * p_abs) * (1.0e5 / p_abs) ** (1.0 / n)
    return k * factor


@njit(cache=True)
def _opening(x: float, overlap: float, clearance: float) -> float:
    if overlap <= 0.0:
        return x
    travel = abs(x) - overlap
    lap = 0.0 if travel <= 0.0 else math.sqrt(travel * travel + clearance * clearance) - clearance
    return lap if x >= 0.0 else -lap


@njit(cache=True)
def _lapped_opening(x: float, overlap: float, overlap_reverse: float, clearance: float, soft: float) -> float:
    """The port opening of a spool whose lands may lap each side otherwise (``overlap_reverse`` on
    the negative side; < 0: ``overlap``), their metering edges rounded over ``soft`` of travel (the
    opening grows as travel^2 / (2 soft) there, then as travel - soft / 2; 0: sharp edges)."""
    if overlap_reverse >= 0.0 and x < 0.0:
        overlap = overlap_reverse
    opening = _opening(x, overlap, clearance)
    if soft > 0.0:
        travel = abs(opening)
        rounded = travel * travel / (2.0 * soft) if travel < soft else travel - 0.5 * soft
        opening = math.copysign(rounded, opening)
    return opening


@njit(cache=True)
def _stribeck_excess(
    speed: float, excess: float, excess_reverse: float, speed_s: float, exponent: float
) -> float:
    """The breakaway excess of a static friction map at ``speed``: excess exp(-(|w| / w_s)^delta),
    the reverse direction's own excess where ``excess_reverse`` >= 0."""
    if excess_reverse >= 0.0 and speed < 0.0:
        excess = excess_reverse
    if exponent == 1.0:
        return excess * math.exp(-abs(speed) / speed_s)
    return excess * math.exp(-((abs(speed) / speed_s) ** exponent))


@njit(cache=True)
def _power_flow(dp: float, conductance: float, match: float, exponent: float, laminar: float) -> float:
    """A flow of exponent ``exponent`` in the drop (1 laminar, 0.5 turbulent), laminar below about
    ``laminar``: Q = G dp ((dp^2 + p_l^2) / (p_m^2 + p_l^2))^((n - 1) / 2), so Q = G p_m at p_m."""
    shape = (dp * dp + laminar * laminar) / (match * match + laminar * laminar)
    return conductance * dp * shape ** (0.5 * (exponent - 1.0))


@njit(cache=True)
def _with_hose(stiffness: float, p: float, compliance: float, stiffening: float) -> float:
    """A volume's stiffness (Pa/m^3) with a hose's wall compliance in series: C_h / (1 + p / p_h),
    the braid taking the load as the pressure rises (0: no hose)."""
    if compliance <= 0.0:
        return stiffness
    return 1.0 / (1.0 / stiffness + compliance / (1.0 + max(p, 0.0) / stiffening))


@njit(cache=True)
def _hysteresis_rate(command: float, follower: float, half_width: float, tau: float) -> float:
    """d/dt of an armature with magnetic hysteresis: it follows the command with a lag ``tau`` once
    the command leaves a band of +-``half_width`` around it, and holds inside the band."""
    error = command - follower
    if error > half_width:
        return (error - half_width) / tau
    if error < -half_width:
        return (error + half_width) / tau
    return 0.0


@njit(cache=True)
def _slip_rate(speed: float, z: float, travel: float) -> float:
    """d/dt of one elasto-plastic (Maxwell-slip) element, z in -1..1: a spring of yield travel
    ``travel`` while it loads, sliding as |z| reaches 1 (a sharp knee, z^8), unloading elastically."""
    if speed * z > 0.0:
        return speed / travel * (1.0 - z**8)
    return speed / travel


@njit(cache=True)
def _drive_ripple(
    t: float, drive: float, chopper: float, chopper_hz: float, share: float, hz: float
) -> float:
    """A switching driver's triangle ripple of amplitude ``chopper`` and a ripple of ``share`` of the
    drive itself (a supply ripple the driver passes on in proportion), added to the drive signal."""
    ripple = 0.0
    if chopper > 0.0:
        ripple += chopper * 2.0 / math.pi * math.asin(math.sin(2.0 * math.pi * chopper_hz * t))
    if share > 0.0:
        ripple += share * drive * math.sin(2.0 * math.pi * hz * t + 0.4)
    return ripple


@njit(cache=True)
def _power_limited_flow(p_gauge: float, power_W: float, q_max: float) -> float:
    """A power-controlled pump's delivery: its largest flow until p q reaches its corner power, then
    q = P / p (the corner rounded: a 4-norm of the two limits)."""
    return 1.0 / ((1.0 / q_max) ** 4 + (max(p_gauge, 0.0) / power_W) ** 4) ** 0.25


@njit(cache=True)
def _kinematic_ripple_of(theta: float, phase: float, pistons: int) -> float:
    """Relative displacement of a unit of ``pistons`` pistons: the active pistons' velocities, mean 1."""
    total = 0.0
    for i in range(pistons):
        s = math.sin(theta + phase + 2.0 * math.pi * i / pistons)
        if s > 0.0:
            total += s
    # mean of the sum of positive half-sines over n pistons: n / pi
    return total / (pistons / math.pi)


@njit(cache=True)
def _kinematic_ripple(theta: float, phase: float) -> float:
    """Relative displacement of the motor's 9-piston unit, mean 1."""
    return _kinematic_ripple_of(theta, phase, PISTONS)


@njit(cache=True)
def _leak(dp: float, r: float, factor: float, turbulent: float) -> float:
    q = factor * dp / r
    if factor != 1.0:
        # worn clearances: the gap flow grows faster than linearly with the pressure drop
        q *= 1.0 + abs(dp) / turbulent * (factor - 1.0) / factor
    return q


@njit(cache=True)
def _interp(table: FloatArray, t: float) -> float:
    pos = t / TABLE_STEP_S
    k = int(pos)
    if k >= table.shape[0] - 1:
        return table[table.shape[0] - 1]
    if k < 0:
        return table[0]
    w = pos - k
    return table[k] * (1.0 - w) + table[k + 1] * w


@njit(cache=True)
def _supply_state(p: FloatArray) -> bool:
    """Whether the supply pressure at the valve is a state (x[10]) of a supply form."""
    return p[DROOP] > 0.0 or p[SLR] > 0.0 or p[PLIM] > 0.0 or p[PPOW] > 0.0 or p[FILTR] > 0.0


@njit(cache=True)
def _valve_opening(spool: float, p: FloatArray) -> float:
    """The valve's port opening at a spool position, mA equivalent (its laps and its travel stop)."""
    opening = _lapped_opening(spool, p[OVL], p[LAPN], p[CLR], p[SOFT])
    if p[STOP] > 0.0:
        opening = max(-p[STOP], min(p[STOP], opening))
    return opening


@njit(cache=True)
def _segment_loss(q: float, laminar: float, turbulent: float) -> float:
    """The pressure loss of a line segment at flow q: laminar, plus a turbulent part where set."""
    if turbulent > 0.0:
        return laminar * q + turbulent * q * abs(q)
    return laminar * q


@njit(cache=True)
def _poppet_flow(dp: float, rpl: float, crack: float, match: float) -> float:
    """A spring-loaded poppet: its lift grows with the pressure above cracking (a hyperbolic corner
    0.2 bar wide), its flow with the lift and the square root of the drop; it passes what the linear
    law dp/Rpl passes at dp = match."""
    corner = 0.2e5
    over = abs(dp) - crack
    lift = 0.5 * (over + math.sqrt(over * over + corner * corner))
    over_m = match - crack
    lift_m = 0.5 * (over_m + math.sqrt(over_m * over_m + corner * corner))
    scale = match / (rpl * lift_m * math.sqrt(match))
    return math.copysign(scale * lift * math.sqrt(abs(dp)), dp)


@njit(cache=True)
def truth_derivative(
    t: float,
    x: FloatArray,
    p: FloatArray,
    current: FloatArray,
    rpl: FloatArray,
    noise: FloatArray,
    dx: FloatArray,
) -> None:
    """dx/dt of the truth rig (module docstring; states in ``STATE_NAMES``)."""
    i_cmd = _interp(current, t) + _interp(noise, t)
    if p[MAINS] > 0.0:
        w = 2.0 * math.pi * p[MAINSHZ] * t
        i_cmd += p[MAINS] * (math.sin(w) + 0.35 * math.sin(2.0 * w + 0.7))
    if p[CHOP] > 0.0 or p[RIPF] > 0.0:
        i_cmd += _drive_ripple(t, i_cmd, p[CHOP], p[CHOPHZ], p[RIPF], p[RIPHZ])
    i_cmd = max(-p[RATED], min(p[RATED], i_cmd))
    if p[PILOT] > 0.0:
        dx[0] = (i_cmd - x[0]) / p[PILOT]
        drive = x[0]
    elif p[HYST] > 0.0:
        dx[0] = _hysteresis_rate(i_cmd, x[0], 0.5 * p[HYST], p[HYSTT])
        drive = x[0]
    else:
        dx[0] = 0.0
        drive = i_cmd
    spool, rate = x[1], x[2]
    if p[SPTAU] > 0.0:
        # a single-stage valve: the spool lags the drive, no second-order dynamics of its own
        dx[1] = (drive - spool) / p[SPTAU]
        dx[2] = 0.0
    else:
        dx[1] = rate
        accel = p[WN] * p[WN] * (drive - spool) - 2.0 * p[ZETA] * p[WN] * rate
        if p[SLEW] > 0.0:
            # a rate-limited spool: the flow-force and pilot-flow limit of a two-stage valve
            limit = p[SLEW]
            if (rate >= limit and accel > 0.0) or (rate <= -limit and accel < 0.0):
                accel = 0.0
        dx[2] = accel

    p_in, p_out, omega, theta, p_pump = x[3], x[4], x[5], x[6], x[7]
    lines = p[LINEL] > 0.0
    p_sup = x[10] if _supply_state(p) else p[PSUP]
    p_va = x[14] if lines else p_in
    p_vb = x[18] if lines else p_out
    opening = _valve_opening(spool, p)
    gain = p[KF] * abs(opening)
    if opening >= 0.0:
        q_in = gain * _g(p_sup - p_va)
        q_out = gain * _g(p_vb)
        q_supply = q_in
    else:
        q_in = -gain * _g(p_va)
        q_out = -gain * _g(p_sup - p_vb)
        q_supply = -q_out
    if p[OVL] > 0.0:
        # the clearance of the overlapped lands leaks a little even when the ports are shut
        q_lap = p[KF] * p[CLR] * 0.05
        q_in += q_lap * (_g(p_sup - p_va) - _g(p_va))
        q_out += q_lap * (_g(p_vb) - _g(p_sup - p_vb))

    ripple = 1.0
    if p[RIP] > 0.0:
        ripple = 1.0 + p[RIP] * (_kinematic_ripple(theta, p[RIPPH]) - 1.0)
    if p[WORN] > 0.0:
        # one piston short of its stroke: its share of the displacement, once per revolution
        ripple -= p[WORN] * max(math.sin(theta + p[RIPPH]), 0.0) * math.pi / PISTONS
    disp = p[DM] * ripple
    pump_disp = p[DP]
    if p[PRIP] > 0.0:
        pump_ripple = _kinematic_ripple_of(theta, p[RIPPH] + 1.0, int(p[PPIST]))
        pump_disp = p[DP] * (1.0 + p[PRIP] * (pump_ripple - 1.0))
    leak_in = _leak(p_in, p[RLKG], p[LEAKF], p[LEAKT])
    leak_out = _leak(p_out, p[RLKG], p[LEAKF], p[LEAKT])
    leak_x = _leak(p_in - p_out, p[RIPL], p[LEAKF], p[LEAKT])
    if p[PORTA] > 0.0:
        leak_in += _power_flow(p_in, p[PORTA] / p[LEAKM], p[LEAKM], 0.5, 1.0e5)
    if p[DRAIN] > 0.0:
        leak_in += _power_flow(p_in, p[DRAIN] / p[LEAKM], p[LEAKM], p[DRAINN], 1.0e5)
        leak_out += _power_flow(p_out, p[DRAIN] / p[LEAKM], p[LEAKM], p[DRAINN], 1.0e5)
    k_port = p[KPM] * p[HOSE]
    air_in = p[AIRIN] if p[AIRIN] > 0.0 else p[AIR]
    if lines:
        # each port volume in three: valve side, mid-line, motor side; two inertances between
        k3 = 3.0 * k_port
        half_l = 0.5 * p[LINEL]
        half_r = 0.5 * p[LINER]
        half_t = 0.5 * p[LINET]
        half_lb = half_l * p[LRET]
        half_rb = half_r * p[LRET]
        half_tb = half_t * p[LRET]
        qa1, qa2, pam = x[11], x[12], x[13]
        qb1, qb2, pbm = x[15], x[16], x[17]
        stiff_in = _with_hose(_stiffness(k3, p_in, air_in, p[AIRN]), p_in, p[HOSEC], p[HOSEP])
        stiff_out = _with_hose(_stiffness(k3, p_out, p[AIR], p[AIRN]), p_out, p[HOSEC], p[HOSEP])
        dx[14] = _stiffness(k3, p_va, p[AIR], p[AIRN]) * (q_in - qa1)
        dx[11] = (p_va - pam - _segment_loss(qa1, half_r, half_t)) / half_l
        dx[13] = _stiffness(k3, pam, p[AIR], p[AIRN]) * (qa1 - qa2)
        dx[12] = (pam - p_in - _segment_loss(qa2, half_r, half_t)) / half_l
        dx[3] = stiff_in * (qa2 - leak_in - leak_x - disp * omega)
        dx[4] = stiff_out * (leak_x + disp * omega - leak_out - qb1)
        dx[15] = (p_out - pbm - _segment_loss(qb1, half_rb, half_tb)) / half_lb
        dx[17] = _stiffness(k3, pbm, p[AIR], p[AIRN]) * (qb1 - qb2)
        dx[16] = (pbm - p_vb - _segment_loss(qb2, half_rb, half_tb)) / half_lb
        dx[18] = _stiffness(k3, p_vb, p[AIR], p[AIRN]) * (qb2 - q_out)
    else:
        for k in range(11, 19):
            dx[k] = 0.0
        stiff_in = _with_hose(_stiffness(k_port, p_in, air_in, p[AIRN]), p_in, p[HOSEC], p[HOSEP])
        stiff_out = _with_hose(_stiffness(k_port, p_out, p[AIR], p[AIRN]), p_out, p[HOSEC], p[HOSEP])
        dx[3] = stiff_in * (q_in - leak_in - leak_x - disp * omega)
        dx[4] = stiff_out * (leak_x + disp * omega - leak_out - q_out)

    if p[LUG] > 0.0:
        z = x[8]
        g = p[TST] + p[LUG] * math.exp(-((omega / p[LUGV]) ** 2))
        dz = omega - p[LUGS0] * abs(omega) * z / g
        dx[8] = dz
        friction = p[LUGS0] * z + p[LUGS1] * dz + p[RL] * omega
    else:
        dx[8] = 0.0
        coulomb = p[TST]
        if p[SEXC] > 0.0 or p[SREV] > 0.0:
            coulomb += _stribeck_excess(omega, p[SEXC], p[SREV], p[SSPD], p[SEXP])
        friction = coulomb * math.tanh(omega / 0.02) + p[RL] * omega
    load_torque = 0.0
    if p[LOADY] > 0.0 or p[LOADP] > 0.0:
        zl = x[9]
        # Bouc-Wen n = 2: z' = (w / x_y)(1 - (beta sign(w z) + gamma) z^2), beta = 0.25, gamma = 0.75
        sign = 1.0 if omega * zl >= 0.0 else -1.0
        dx[9] = omega / p[LOADX] * (1.0 - (0.25 * sign + 0.75) * zl * zl)
        yield_Nm = p[LOADY]
        if p[LOADP] > 0.0:
            # a seal or brake whose normal force is the line pressure
            yield_Nm += p[LOADP] * max(p_pump - p[PBP], 0.0)
        load_torque = yield_Nm * zl
    else:
        dx[9] = 0.0
    for k in range(3):
        dx[SLIP_STATES[k]] = 0.0
    if p[SLIP] > 0.0:
        for k in range(3):
            z_k = x[SLIP_STATES[k]]
            dx[SLIP_STATES[k]] = _slip_rate(omega, z_k, p[SLIPX] * SLIP_ANGLES[k])
            load_torque += p[SLIP] * SLIP_SHARES[k] * z_k
    torque = (p_in - p_out) * disp - friction - (p_pump - p[PBP]) * pump_disp - load_torque
    dx[5] = torque / p[J]
    dx[6] = omega
    dp_load = p_pump - p[PBP]
    q_load = dp_load / rpl_value(rpl, t)
    if p[KNEE] > 0.0:
        q_load *= 1.0 - math.exp(-abs(dp_load) / p[KNEE])
    if p[OTRANS] > 0.0:
        q_load *= math.sqrt((p[OMATCH] + p[OTRANS]) / (abs(dp_load) + p[OTRANS]))
    if p[CRACK] > 0.0:
        q_load = _poppet_flow(dp_load, rpl_value(rpl, t), p[CRACK], p[OMATCH])
    if p[LOADN] != 1.0:
        q_load = _power_flow(dp_load, 1.0 / rpl_value(rpl, t), p[LOADM], p[LOADN], 0.5e5)
    if p[LOADFF] > 0.0:
        q_load *= (1.0 + p[LOADM] / p[LOADFF]) / (1.0 + abs(dp_load) / p[LOADFF])
    if p[MAKEUP] > 0.0 and p_pump < p[MAKEUP]:
        q_load -= (p[MAKEUP] - p_pump) / p[MAKEUPR]
    dx[7] = _stiffness(p[KPP] * p[HOSE], p_pump, p[AIR], p[AIRN]) * (pump_disp * omega - q_load)
    dx[19] = 0.0
    if p[DROOP] > 0.0:
        # compensator: full pump flow up to the set pressure, none at set + droop
        opening_c = min(max((p[PSUP] + 0.5 * p[DROOP] - p_sup) / p[DROOP], 0.0), 1.0)
        dx[10] = p[KACC] * (p[QPUMP] * opening_c - q_supply - 1.0e-12 * p_sup)
    elif p[SLR] > 0.0:
        # the hose from an ideal source at the set pressure to the volume at the valve's P port
        q_line = x[19]
        dx[19] = (p[PSUP] - p_sup - (p[SLR] * abs(q_line) + p[SLLAM]) * q_line) / p[SLL]
        dx[10] = p[SPK] * (q_line - q_supply)
    elif p[PLIM] > 0.0:
        # the pump's whole flow goes to the valve, or over the relief valve once at its setting
        q_relief = max(p_sup - p[PSUP], 0.0) / p[RELR]
        dx[10] = p[PVK] * (p[PLIM] - q_supply - q_relief)
    elif p[PPOW] > 0.0:
        # the pump gives what its power allows at the supply pressure, the rest over the relief
        q_relief = max(p_sup - p[PSUP], 0.0) / p[RELR]
        dx[10] = p[PVK] * (_power_limited_flow(p_sup, p[PPOW], p[PMAXQ]) - q_supply - q_relief)
    elif p[FILTR] > 0.0:
        # a filter between an ideal source and the valve's P port: laminar through the element,
        # and a bypass valve opening above its cracking drop at a twentieth of its resistance
        drop = p[PSUP] - p_sup
        bypass = math.copysign(max(abs(drop) - p[FILTBY], 0.0), drop)
        dx[10] = p[FILTK] * (drop / p[FILTR] + bypass / (0.05 * p[FILTR]) - q_supply)
    else:
        dx[10] = 0.0


@njit(cache=True)
def rpl_value(rpl: FloatArray, t: float) -> float:
    # the loading valve's resistance switches: held, not interpolated
    k = min(max(int(t / TABLE_STEP_S), 0), rpl.shape[0] - 1)
    return rpl[k]


@njit(cache=True)
def _rk4_run(
    x0: FloatArray,
    p: FloatArray,
    current: FloatArray,
    rpl: FloatArray,
    noise: FloatArray,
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
            truth_derivative(t, x, p, current, rpl, noise, k1)
            for i in range(n):
                tmp[i] = x[i] + 0.5 * h * k1[i]
            truth_derivative(t + 0.5 * h, tmp, p, current, rpl, noise, k2)
            for i in range(n):
                tmp[i] = x[i] + 0.5 * h * k2[i]
            truth_derivative(t + 0.5 * h, tmp, p, current, rpl, noise, k3)
            for i in range(n):
                tmp[i] = x[i] + h * k3[i]
            truth_derivative(t + h, tmp, p, current, rpl, noise, k4)
            for i in range(n):
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            # the oil cannot hold tension: pressures stay above -0.9 bar gauge
            for i in (3, 4, 7, 10, 13, 14, 17, 18):
                if x[i] < -0.9e5:
                    x[i] = -0.9e5
            t += h
        for i in range(n):
            if not math.isfinite(x[i]):
                return k
    return n_out


def initial_state(p: TruthParams, current0: float) -> FloatArray:
    x = np.zeros(N_STATES)
    x[0] = current0
    x[1] = current0
    x[3] = x[4] = 0.5 * p.Psup
    x[7] = p.Pbp
    x[10] = p.Psup
    x[13] = x[14] = 0.5 * p.Psup
    x[17] = x[18] = 0.5 * p.Psup
    return x


def law_generator(case_seed: int, index: int) -> np.random.Generator:
    """The random draws of a case's ``index``-th hidden effect in a law of the ``*_laws`` families:
    a stream of its own, apart from the case's perturbation, excitation and noise streams."""
    return np.random.default_rng([case_seed, 39, index])


@dataclass
class TruthRun:
    """A simulated recording: the 10 kHz states and the 1 kHz logged signals."""

    time_s: FloatArray
    logged: dict[str, FloatArray]
    fine_states: FloatArray


#: How a recording starts (``simulate_truth``): the rig settled at the first inputs; at rest with the
#: first current already commanded (logging starts with the drive enable: the shaft still, both
#: motor ports at half the supply, the loading line at its back pressure); or mid-motion (settled at
#: another current, the first current applied ``MOVING_LEAD_S`` before the first sample).
STARTS = ("settled", "rest", "moving")
MOVING_LEAD_S = 0.06
MOVING_OFFSET_MA = -3.0


def _start_state(
    params: TruthParams, p: FloatArray, current0: float, rpl0: float, settle_s: float, start: str
) -> FloatArray:
    """The rig's state at the first logged sample (``STARTS``)."""
    out_every = round(TABLE_STEP_S / FINE_STEP_S)

    def hold(x0: FloatArray, current: float, seconds: float) -> FloatArray:
        n = round(seconds / TABLE_STEP_S)
        buffer = np.zeros((n, N_STATES))
        table = np.full(n + 2, current)
        done = _rk4_run(
            x0, p, table, np.full(n + 2, rpl0), np.zeros(n + 2), n, out_every, FINE_STEP_S, buffer
        )
        if done < n:
            raise RuntimeError("truth simulation diverged before the run started")
        return buffer[-1].copy()

    if start == "rest":
        return initial_state(params, current0)
    if start == "moving":
        before = current0 + MOVING_OFFSET_MA
        x = hold(initial_state(params, before), before, settle_s)
        x_start = hold(x, current0, MOVING_LEAD_S)
    elif start == "settled":
        x_start = hold(initial_state(params, current0), current0, settle_s)
    else:
        raise ValueError(f"start must be one of {STARTS}, not {start!r}")
    x_start[6] = 0.0
    return x_start


def simulate_truth(
    params: TruthParams,
    current_mA: FloatArray,
    rpl_Nsm5: FloatArray,
    duration_s: float,
    seed: int,
    settle_s: float = 1.5,
    start: str = "settled",
) -> FloatArray:
    """The 10 kHz states of a run (inputs given at 10 kHz), started as ``start`` says (``STARTS``)."""
    rng = np.random.default_rng(seed)
    n_table = current_mA.size
    noise = np.zeros(n_table)
    if params.noise_mA > 0.0:
        # band-limited (first-order, 30 Hz) random current noise of rms noise_mA
        white = rng.standard_normal(n_table)
        alpha = math.exp(-2.0 * math.pi * 30.0 * TABLE_STEP_S)
        coloured = np.empty(n_table)
        acc = 0.0
        for k in range(n_table):
            acc = alpha * acc + (1.0 - alpha) * white[k]
            coloured[k] = acc
        noise = params.noise_mA * coloured / (np.std(coloured) or 1.0)
    p = _array(params)
    out_every = round(TABLE_STEP_S / FINE_STEP_S)
    x_start = _start_state(params, p, float(current_mA[0]), float(rpl_Nsm5[0]), settle_s, start)
    n_out = round(duration_s / TABLE_STEP_S) + 1
    states = np.zeros((n_out, N_STATES))
    done = _rk4_run(x_start, p, current_mA, rpl_Nsm5, noise, n_out, out_every, FINE_STEP_S, states)
    if done < n_out:
        raise RuntimeError(f"truth simulation diverged at t = {done * TABLE_STEP_S:.4f} s")
    return states


@dataclass(frozen=True)
class SensorModel:
    """Transducers of the rig: noise, quantisation, and the sensor effects' own forms."""

    delay_samples: dict[str, int] = dataclasses.field(default_factory=dict)  # at 10 kHz
    lag_s: dict[str, float] = dataclasses.field(default_factory=dict)
    gain: dict[str, float] = dataclasses.field(default_factory=dict)
    bias: dict[str, float] = dataclasses.field(default_factory=dict)
    quadratic: dict[str, float] = dataclasses.field(default_factory=dict)  # fraction of range^-1
    # a transducer's soft saturation y = tanh(c y) / c, c per signal (its unit^-1; none where absent)
    saturation: dict[str, float] = dataclasses.field(default_factory=dict)


TRANSDUCERS = {
    "p_motor_in_bar": (0.05, 250.0 / 65536),
    "p_motor_out_bar": (0.05, 250.0 / 65536),
    "p_pump_bar": (0.05, 250.0 / 65536),
    "speed_rad_s": (0.1, 0.01),
    "flow_in_lpm": (0.02, 0.005),
    "angle_rad": (0.0, 2.0 * math.pi / 4096),
}


def readings_of(states: FloatArray, params: TruthParams) -> dict[str, FloatArray]:
    """The physical signals at 10 kHz (before the sensors)."""
    p = params
    p_array = _array(p)
    opening = np.array([_valve_opening(float(x), p_array) for x in states[:, 1]])
    lines = p.line_inertance > 0.0
    p_sup = states[:, 10] if _supply_state(p_array) else np.full(states.shape[0], p.Psup)
    p_va = states[:, 14] if lines else states[:, 3]
    g = np.vectorize(_g)
    q_in = np.where(
        opening >= 0.0, p.kf * np.abs(opening) * g(p_sup - p_va), -p.kf * np.abs(opening) * g(p_va)
    )
    return {
        "p_motor_in_bar": states[:, 3] / 1e5,
        "p_motor_out_bar": states[:, 4] / 1e5,
        "p_pump_bar": states[:, 7] / 1e5,
        "speed_rad_s": states[:, 5],
        "angle_rad": states[:, 6],
        "flow_in_lpm": q_in * 6.0e4,
    }


def log_signals(
    physical: dict[str, FloatArray],
    sensors: SensorModel,
    seed: int,
    decimate: int = 10,
    noisy: bool = True,
    transducers: dict[str, tuple[float, float]] | None = None,
) -> dict[str, FloatArray]:
    """What the data logger records at 1 kHz: sensor dynamics, delay, calibration, noise, steps
    (``noisy=False``: the transducers' dynamics and calibration only, for the oracle);
    ``transducers``: (noise sigma, quantisation step) per signal, the hst rig's by default."""
    transducers = TRANSDUCERS if transducers is None else transducers
    rng = np.random.default_rng(seed + 7919)
    logged = {}
    for name, series in physical.items():
        values = series.copy()
        lag = sensors.lag_s.get(name, 0.0)
        if lag > 0.0:
            alpha = math.exp(-TABLE_STEP_S / lag)
            filtered = np.empty_like(values)
            acc = values[0]
            for k in range(values.size):
                acc = alpha * acc + (1.0 - alpha) * values[k]
                filtered[k] = acc
            values = filtered
        delay = sensors.delay_samples.get(name, 0)
        if delay > 0:
            values = np.concatenate([np.full(delay, values[0]), values[:-delay]])
        values = values[::decimate]
        span = float(np.ptp(values)) or 1.0
        curvature = sensors.saturation.get(name, 0.0)
        if curvature > 0.0:
            values = np.tanh(curvature * values) / curvature
        values = sensors.gain.get(name, 1.0) * values + sensors.bias.get(name, 0.0)
        quad = sensors.quadratic.get(name, 0.0)
        if quad:
            centre = float(np.mean(values))
            values = values + quad * (values - centre) ** 2 / span
        sigma, step = transducers.get(name, (0.0, 0.0)) if noisy else (0.0, 0.0)
        if sigma > 0.0:
            values = values + sigma * rng.standard_normal(values.size)
        if step > 0.0:
            values = np.round(values / step) * step
        logged[name] = values
    return logged


def reference_check(params: TruthParams, duration_s: float = 0.2) -> dict[str, Any]:
    """The RK4 truth against scipy Radau on the same equations over a current step (test helper)."""
    from scipy.integrate import solve_ivp

    n = round(duration_s / TABLE_STEP_S) + 2
    t_table = np.arange(n) * TABLE_STEP_S
    current = np.where(t_table < 0.3 * duration_s, 3.0, 8.0)
    rpl = np.full(n, 5e9)
    noise = np.zeros(n)
    p = _array(params)
    x0 = initial_state(params, 3.0)
    settle = np.zeros((4000, N_STATES))
    _rk4_run(x0, p, np.full(4002, 3.0), np.full(4002, 5e9), np.zeros(4002), 4000, 20, FINE_STEP_S, settle)
    x_start = settle[-1].copy()
    n_out = round(duration_s / TABLE_STEP_S) + 1
    fine = np.zeros((n_out, N_STATES))
    _rk4_run(x_start, p, current, rpl, noise, n_out, 20, FINE_STEP_S, fine)
    dx = np.empty(N_STATES)

    def rhs(t: float, x: FloatArray) -> FloatArray:
        truth_derivative(t, np.ascontiguousarray(x), p, current, rpl, noise, dx)
        return dx.copy()

    t_eval = np.arange(n_out) * TABLE_STEP_S
    # typical magnitudes of the states (pilot, spool, rate, pressures, speed, angle, friction
    # states, supply, line flows and pressures, the supply hose's flow, the Maxwell-slip elements)
    scale = np.array(
        [
            1,
            1,
            1e3,
            1e6,
            1e6,
            10,
            1,
            1e6,
            1,
            1,
            1e6,
            1e-5,
            1e-5,
            1e6,
            1e6,
            1e-5,
            1e-5,
            1e6,
            1e6,
            1e-5,
            1,
            1,
            1,
        ]
    )
    sol = solve_ivp(
        rhs, (0.0, t_eval[-1]), x_start, method="Radau", t_eval=t_eval, rtol=1e-8, atol=1e-8 * scale
    )
    return {"rk4": fine, "radau": sol.y.T, "success": bool(sol.success)}
