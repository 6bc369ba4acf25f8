"""Switchable unmodelled effects: the physical forms of the sim-to-real gap library.

Each function below is the equation of one effect; the effects' forms at a rig's sites
(``hil_plant.effects``) and the press's equations (``hil_plant.rigs.mts_press.equations``) call them
to add the effects to the nominal models of the papers. The gap diagnosis (``hil_plant.gap``) fits
their parameters. Every effect has a null value of its parameters at which the nominal model is
recovered exactly. The effect ids are those of ``hil_plant.gap.effects.EFFECT_IDS``.

``valve_dead_band`` (Dasgupta 2006 sec. 5.3.5)::

    x_eff = sign(x) max(|x| - x_db, 0)          spool opening after a lap of half-width x_db
                                                (``hil_plant.models.valve.dead_band``)

``friction_stiction`` (Coulomb/stiction/Stribeck at low speed; Dasgupta 2006 Tst, "would be expected
at much lower motor speed")::

    T_s(w) = (T_break - T_c) exp(-(w / w_str)^2) tanh(w / w_reg)       added to Coulomb + viscous

    T_break breakaway torque or force above the Coulomb level T_c; w_str Stribeck speed

  or, where the seals' bristles (presliding) carry the friction, the LuGre form (Canudas de Wit,
  Olsson, Astrom, Lischinsky 1995, eqs. 1-4) in place of the rig's Coulomb term::

    F = w + (sigma_1 / sigma_0) w',   w' = sigma_0 (v - |v| w / g(v)),
    g(v) = F_c + (F_break - F_c) exp(-(v / v_str)^2)

    w = sigma_0 z the bristles' force (N or N m; z their mean deflection), sigma_0 their stiffness
    (N/m or N m/rad), sigma_1 their damping (N s/m or N m s/rad). Sliding steadily, w = g(v) sign(v)
    and F is the Stribeck map above; in presliding the drive sits on the bristles' spring and
    damper, which a static map cannot give.

``load_friction`` (yield, Coulomb or hysteretic friction of the driven load; Bouc-Wen form)::

    F = F_y z,   z' = (v / x_y) (1 - |z|^n (beta sign(v z) + 1 - beta))

    F_y yield force (N) or torque (N m); x_y yield displacement (m) or angle (rad): how far the load
    moves before it slides; n shape (1: Dahl, 2: the MR damper's usual choice); beta in (0, 1]
    the unloading stiffness. |z| <= 1, so F is bounded by F_y; for x_y -> 0 it becomes Coulomb
    friction F_y sign(v).

``load_valve_nonlinear`` (the loading valve's flow law other than linear; Dasgupta 2006
sec. 5.2), in three forms, each fitted on its own (held-out data picks one)::

    cracking:   Q = softplus(dp - p_c) / Rpl     the poppet stays shut below p_c, linear above it
                                                 (``hil_plant.models.relief.loading_valve_flow``)
    poppet:     Q = dp / Rpl * f(dp / p_f),  f(x) = x / (1 + x^m)^(1/m)
                                                 the poppet lifts in proportion to the pressure on
                                                 its seat until it reaches its stop at p_f (m: how
                                                 sharp the stop); Q ~ dp^2 / (Rpl p_f) near shut,
                                                 linear through the origin when fully open
    orifice:    Q = (1 - a) Q_rig + a sqrt(p_m) g(dp) / Rpl
                                                 a throttle whose flow follows the square-root law,
                                                 its opening set by the load setting Rpl: at dp = p_m
                                                 it passes dp / Rpl; a blends it with the rig's law

``piston_ripple`` (multi-piston flow and torque ripple; Dasgupta 2006 "dynamics of the
multi-piston machine")::

    D(theta) = D (1 + a cos(k theta) + b sin(k theta)),   k = 2 N for an odd number N of pistons

    the displacement that sets both the flow D(theta) w and the torque D(theta) dp; the relative
    amplitude sqrt(a^2 + b^2) is of order 1/(N^2) for a swash-plate unit (about 1-2 % for N = 9)

``bulk_modulus`` (air in oil, hose compliance; Dasgupta 2006 sec. 5.3.2)::

    K_eff(p) = r K / (1 + beta_oil x_air p_atm / p_abs^2),   p_abs = p + p_atm

    isothermal free air of volume fraction x_air (at atmospheric pressure) in oil of bulk modulus
    beta_oil; r the stiffness ratio of flexible hoses (r < 1). At low pressure the air dominates.
    Polytropic air (exponent n, 1 < n <= 1.4: compressed faster than it exchanges heat) has the
    stiffness n p_abs instead of p_abs at its volume x_air (p_atm / p_abs)^(1/n):
    K_eff = r K / (1 + beta_oil x_air p_atm^(1/n) / (n p_abs^(1+1/n)))

``line_dynamics`` (fluid inertia in the lines; Dasgupta 2006 "fluid inertia is neglected")::

    q_line' = (p_up - p_down - R_line q_line) / L,   L = rho l / A   (kg/m^4)

    each port volume is split in two halves joined by the line: the valve side and the motor side

``valve_dynamics`` (spool bandwidth, the valve's natural frequency and damping differ from the
datasheet class)::

    wn_eff = r_wn wn,   zeta_eff = r_zeta zeta       (second-order spool, Dasgupta eq. 3.3)

``supply_pressure_droop`` (a supply that sags with the flow drawn), in three families::

    flow droop:       p_S,eff = p_S - k_d q_S,  q_S = K x g(p_S,eff - p_port)   solved by Newton
    line resistance:  p_S,eff = p_S - R q_S |q_S|                  the line in series with the edge
    accumulator:      p_S,eff = p_S - s,  s' = k(p) (q_S - q_pump min(s / b, 1)),
                      k(p) = k_S (p_abs / p_S,abs)^(1 + 1/n)        a gas-charged volume the pump
                                                                   refills at its flow
    on a supply node that is a state (the cylinder), the same gas beside the node's oil:
                      -dV/dp = V_g (p_set,abs / p_abs)^(1/n) / (n p_abs)   V_g the gas volume at
                                                                   the set pressure

``leakage_change`` (worn motor clearances)::

    Q_cross = f_cross (Pmi - Pmo) / Ripl,   Q_ext = f_ext p / Rlkg       f = 1 nominal

``drive_current_noise`` (fluctuation of the drive current over its set value; Dasgupta 2006 sec. 5.2,
Fig. 6: amplifier or mains ripple)::

    i_eff = i + a sin(2 pi f t) + b cos(2 pi f t)

``sensor_delay`` and ``sensor_bias_gain`` act on the readings, not the plant::

    y_meas(t) = y(t - tau_s)                         transport delay of signal s
    y_meas = g_s y + b_s                             calibration gain and offset of signal s

Symbols are in SI units unless the name says otherwise (spool in mA for the hst plant).
"""

from __future__ import annotations

import math

from numba import njit

from hil_plant.effects.bulk_modulus import P_ATM_PA
from hil_plant.models.orifice import regularised_sqrt


@njit(cache=True)
def drooped_supply_pressure(
    gain: float, p_nominal_Pa: float, p_port_Pa: float, droop_Pa_s_m3: float, dp_lam_Pa: float
) -> float:
    """p_S,eff = p_S - k_d q with q = gain g(p_S,eff - p_port) (``supply_pressure_droop``).

    h(q) = q - gain g(p_S - k_d q - p_port) is increasing and convex in q, so Newton's method from
    the undrooped flow (where h >= 0) converges monotonically from above.
    """
    if droop_Pa_s_m3 <= 0.0 or gain <= 0.0:
        return p_nominal_Pa
    q = gain * regularised_sqrt(p_nominal_Pa - p_port_Pa, dp_lam_Pa)
    for _ in range(6):
        dp = p_nominal_Pa - droop_Pa_s_m3 * q - p_port_Pa
        if abs(dp) >= dp_lam_Pa:
            slope = 0.5 / math.sqrt(abs(dp))
        else:
            ratio = dp / dp_lam_Pa
            slope = (1.25 - 0.75 * ratio * ratio) / math.sqrt(dp_lam_Pa)
        h = q - gain * regularised_sqrt(dp, dp_lam_Pa)
        q -= h / (1.0 + gain * droop_Pa_s_m3 * slope)
    return p_nominal_Pa - droop_Pa_s_m3 * q


@njit(cache=True)
def line_loss_supply_pressure(
    gain: float, p_nominal_Pa: float, p_port_Pa: float, loss_Pa_s2_m6: float
) -> float:
    """p_S,eff = p_S - R q|q| with q = gain sqrt(p_S,eff - p_port) (``supply_pressure_droop``).

    The line and the metering edge are two orifices in series: the drop shares in the ratio of
    their squared resistances, p_S - p_S,eff = (p_S - p_port) R K^2 / (1 + R K^2), in either flow
    direction (exact where the edge is turbulent; the same smooth share in its laminar region).
    """
    if loss_Pa_s2_m6 <= 0.0 or gain <= 0.0:
        return p_nominal_Pa
    share = loss_Pa_s2_m6 * gain * gain
    return p_nominal_Pa - (p_nominal_Pa - p_port_Pa) * share / (1.0 + share)


@njit(cache=True)
def laminar_line_loss_supply_pressure(
    gain: float, p_nominal_Pa: float, p_port_Pa: float, laminar_Pa_s_m3: float, loss_Pa_s2_m6: float
) -> float:
    """p_S,eff = p_S - R_l q - R q|q| with q = gain sqrt(p_S,eff - p_port) (``supply_pressure_droop``):
    a line with a laminar loss (its length, Hagen-Poiseuille) beside the turbulent one (its
    fittings and bends), in series with the metering edge.

    The drop dp = p_S - p_port drives q through all three: (1/K^2 + R) q^2 + R_l q = dp, solved for
    q = 2 dp / (R_l + sqrt(R_l^2 + 4 (1/K^2 + R) dp)) (the form without cancellation), by symmetry
    for either sign of dp. Without the laminar loss it is ``line_loss_supply_pressure``, exactly.
    """
    if laminar_Pa_s_m3 <= 0.0:
        return line_loss_supply_pressure(gain, p_nominal_Pa, p_port_Pa, loss_Pa_s2_m6)
    if gain <= 0.0:
        return p_nominal_Pa
    dp = abs(p_nominal_Pa - p_port_Pa)
    turbulent = max(loss_Pa_s2_m6, 0.0)
    quadratic = 1.0 / (gain * gain) + turbulent
    q = 2.0 * dp / (laminar_Pa_s_m3 + math.sqrt(laminar_Pa_s_m3 * laminar_Pa_s_m3 + 4.0 * quadratic * dp))
    drop = laminar_Pa_s_m3 * q + turbulent * q * q
    return p_nominal_Pa - drop if p_nominal_Pa >= p_port_Pa else p_nominal_Pa + drop


@njit(cache=True)
def accumulator_sag_rate(
    sag_Pa: float,
    q_drawn_m3_s: float,
    p_set_Pa: float,
    stiffness_Pa_m3: float,
    q_pump_m3_s: float,
    gas_exponent: float,
    band_Pa: float,
) -> float:
    """ds/dt of an accumulator's sag s = p_set - p below its set pressure (``supply_pressure_droop``).

    The gas (p V^n constant) stiffens as it is compressed: dp/dV = n p / V = k_S (p / p_set)^(1+1/n)
    in absolute pressures, k_S its value at p_set. The pump refills at its flow, its compensator
    throttling it over the band as p returns to p_set (and relieving above it).
    """
    p_abs = max(p_set_Pa - sag_Pa + P_ATM_PA, 0.2e5)
    ratio = p_abs / (p_set_Pa + P_ATM_PA)
    stiffness = stiffness_Pa_m3 * ratio ** (1.0 + 1.0 / gas_exponent)
    refill = q_pump_m3_s * min(sag_Pa / band_Pa, 1.0)
    return stiffness * (q_drawn_m3_s - refill)


@njit(cache=True)
def gas_compliance(p_Pa: float, p_set_Pa: float, gas_at_set_m3: float, exponent: float) -> float:
    """-dV/dp of a gas charge (p V^n constant), m^3/Pa, at gauge pressure p: V_g at the set pressure
    (``supply_pressure_droop``'s accumulator on a supply node). The gas is held at a fifth of an
    atmosphere absolute at least, as a solver may step below it."""
    p_abs = max(p_Pa + P_ATM_PA, 0.2e5)
    return gas_at_set_m3 * ((p_set_Pa + P_ATM_PA) / p_abs) ** (1.0 / exponent) / (exponent * p_abs)
