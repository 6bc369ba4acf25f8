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
N_STATES = 20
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
) = range(len(_F))
assert len(_F) == 56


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
def _kinematic_ripple(theta: float, phase: float) -> float:
    """Relative displacement of a 9-piston unit: the active pistons' velocities, mean 1."""
    total = 0.0
    for i in range(PISTONS):
        s = math.sin(theta + phase + 2.0 * math.pi * i / PISTONS)
        if s > 0.0:
            total += s
    # mean of sum of positive half-sines over 9 pistons: 9 / pi
    return total / (PISTONS / math.pi)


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
    return p[DROOP] > 0.0 or p[SLR] > 0.0 or p[PLIM] > 0.0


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
    i_cmd = max(-p[RATED], min(p[RATED], i_cmd))
    if p[PILOT] > 0.0:
        dx[0] = (i_cmd - x[0]) / p[PILOT]
        drive = x[0]
    else:
        dx[0] = 0.0
        drive = i_cmd
    spool, rate = x[1], x[2]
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
    opening = _opening(spool, p[OVL], p[CLR])
    if p[STOP] > 0.0:
        opening = max(-p[STOP], min(p[STOP], opening))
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
    disp = p[DM] * ripple
    leak_in = _leak(p_in, p[RLKG], p[LEAKF], p[LEAKT])
    leak_out = _leak(p_out, p[RLKG], p[LEAKF], p[LEAKT])
    leak_x = _leak(p_in - p_out, p[RIPL], p[LEAKF], p[LEAKT])
    k_port = p[KPM] * p[HOSE]
    if lines:
        # each port volume in three: valve side, mid-line, motor side; two inertances between
        k3 = 3.0 * k_port
        half_l = 0.5 * p[LINEL]
        half_r = 0.5 * p[LINER]
        qa1, qa2, pam = x[11], x[12], x[13]
        qb1, qb2, pbm = x[15], x[16], x[17]
        dx[14] = _stiffness(k3, p_va, p[AIR], p[AIRN]) * (q_in - qa1)
        dx[11] = (p_va - pam - half_r * qa1) / half_l
        dx[13] = _stiffness(k3, pam, p[AIR], p[AIRN]) * (qa1 - qa2)
        dx[12] = (pam - p_in - half_r * qa2) / half_l
        dx[3] = _stiffness(k3, p_in, p[AIR], p[AIRN]) * (qa2 - leak_in - leak_x - disp * omega)
        dx[4] = _stiffness(k3, p_out, p[AIR], p[AIRN]) * (leak_x + disp * omega - leak_out - qb1)
        dx[15] = (p_out - pbm - half_r * qb1) / half_l
        dx[17] = _stiffness(k3, pbm, p[AIR], p[AIRN]) * (qb1 - qb2)
        dx[16] = (pbm - p_vb - half_r * qb2) / half_l
        dx[18] = _stiffness(k3, p_vb, p[AIR], p[AIRN]) * (qb2 - q_out)
    else:
        for k in range(11, 19):
            dx[k] = 0.0
        dx[3] = _stiffness(k_port, p_in, p[AIR], p[AIRN]) * (q_in - leak_in - leak_x - disp * omega)
        dx[4] = _stiffness(k_port, p_out, p[AIR], p[AIRN]) * (leak_x + disp * omega - leak_out - q_out)

    if p[LUG] > 0.0:
        z = x[8]
        g = p[TST] + p[LUG] * math.exp(-((omega / p[LUGV]) ** 2))
        dz = omega - p[LUGS0] * abs(omega) * z / g
        dx[8] = dz
        friction = p[LUGS0] * z + p[LUGS1] * dz + p[RL] * omega
    else:
        dx[8] = 0.0
        coulomb = p[TST]
        if p[SEXC] > 0.0:
            coulomb += p[SEXC] * math.exp(-abs(omega) / p[SSPD])
        friction = coulomb * math.tanh(omega / 0.02) + p[RL] * omega
    load_torque = 0.0
    if p[LOADY] > 0.0:
        zl = x[9]
        # Bouc-Wen n = 2: z' = (w / x_y)(1 - (beta sign(w z) + gamma) z^2), beta = 0.25, gamma = 0.75
        sign = 1.0 if omega * zl >= 0.0 else -1.0
        dx[9] = omega / p[LOADX] * (1.0 - (0.25 * sign + 0.75) * zl * zl)
        load_torque = p[LOADY] * zl
    else:
        dx[9] = 0.0
    torque = (p_in - p_out) * disp - friction - (p_pump - p[PBP]) * p[DP] - load_torque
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
    if p[MAKEUP] > 0.0 and p_pump < p[MAKEUP]:
        q_load -= (p[MAKEUP] - p_pump) / p[MAKEUPR]
    dx[7] = _stiffness(p[KPP] * p[HOSE], p_pump, p[AIR], p[AIRN]) * (p[DP] * omega - q_load)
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
    opening = np.array([_opening(float(x), p.overlap_mA, p.clearance_mA) for x in states[:, 1]])
    if p.spool_stop_mA > 0.0:
        opening = np.clip(opening, -p.spool_stop_mA, p.spool_stop_mA)
    lines = p.line_inertance > 0.0
    p_sup = states[:, 10] if _supply_state(_array(p)) else np.full(states.shape[0], p.Psup)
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
    # states, supply, line flows and pressures, the supply hose's flow)
    scale = np.array(
        [1, 1, 1e3, 1e6, 1e6, 10, 1, 1e6, 1, 1, 1e6, 1e-5, 1e-5, 1e6, 1e6, 1e-5, 1e-5, 1e6, 1e6, 1e-5]
    )
    sol = solve_ivp(
        rhs, (0.0, t_eval[-1]), x_start, method="Radau", t_eval=t_eval, rtol=1e-8, atol=1e-8 * scale
    )
    return {"rk4": fine, "radau": sol.y.T, "success": bool(sol.success)}
