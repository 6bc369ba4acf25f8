"""Plant ``cylinder``: FESTO TP511 rig, MOOG DDV633 valve -> differential cylinder (Hancu, Maties,
Balan 2005).

States x (units)::

    0 spool_frac     spool opening, -1..1 (first order, eq. 8)
    1 position_m     piston position y, 0..stroke
    2 velocity_m_s   y'
    3 p1_Pa          bore-side pressure (port A)
    4 p2_Pa          rod-side pressure (port B)
    5 ps_Pa          supply pressure: a state, fed by the constant-flow pump
    6 pid_integral   integral of the position error, mm s (built-in PID only)
    7 pid_filter_mm  first-order filtered position for the derivative (built-in PID only)

Inputs u: ``valve_cmd_pct`` (-100..100), ``load_mass_kg``, ``load_force_N`` (opposing extension),
``position_setpoint_mm`` (used only by the optional built-in PID).

Equations::

    spool (eq. 8):          tau xs' = U/100 - xs
    valve (eqs. 10-11):     four-orifice critically lapped bridge, QC1 = q_A, QC2 = q_B
                            (``hil_plant.models.valve``), K_v = Q_n / sqrt(dp_n) per land, plus a
                            laminar null leakage G from P to each port and from each port to T;
                            its P port sees ps (the paper's pump pressure: no line between them)
    chambers (eqs. 5-6):    ``hil_plant.models.cylinder``
    supply line:            ps' = eps_eff(ps)/Vs (QS - Q_relief(ps) - Q_P)   (no accumulator on it)
    piston (eqs. 12-13):    M y'' = p1 A1 - p2 A2 - (Fc tanh(y'/v_s) + c y') - F_R + F_stop
    built-in PID (Fig. 6):  e = r - y;  u = Kp e + Ki I - Kd d(y_f)/dt,  y_f' = (y - y_f)/tau_d,
                            I' = e + (sat(u) - u) / (Ki T_t)  (derivative on measurement,
                            back-calculation anti-windup), U = sat(u) to +-100 %

Outputs (canonical names): spool_pos_pct, p_a_bar, p_b_bar, p_supply_bar, position_mm,
velocity_mm_s.

Choices where the paper is silent (also in configs/cylinder_festo_tp511.yaml): DDV633 rated flow
10 l/min at 35 bar per land (a mid-size variant of the series), tau = 2.3 ms (70 Hz at -3 dB,
1/(2 pi 70)), null leakage 1e-13 m^3/(s Pa) per path, supply line volume 0.1 l, relief cracking at
57 bar with 3 bar override (full pump flow at the paper's pmax = 60 bar), Coulomb friction 15 N and
viscous 150 N s/m (a 16 mm bore cylinder's seal friction; the paper gives the form, not the numbers).

Sites where effects attach (``hil_plant.models.compose``; the effects in
``hil_plant.rigs.cylinder.effects``), each written below as its identity, the paper's term:
drive_command (the valve command), spool_lag (tau), spool_rate (xs', as eq. 8 gives it),
valve_opening (the spool opening), supply_pressure (the pressure the valve's P port sees: ps),
leakage_conductances (the null leakage and K1), cross_leakage (K1 (p1 - p2), the flow past the
piston), port_stiffness (beta), pump_flow (Qs),
supply_stiffness (eps_eff/Vs, the supply node's stiffness over its volume),
friction_excess and load_reaction (forces beyond Coulomb and viscous) and effect_states (the
derivatives of states effects add).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from hil_plant.models.base import FloatArray, ModelParams, PlantModel
from hil_plant.models.compose import Site, Template, compose
from hil_plant.models.cylinder import chamber_volumes, end_stop_force
from hil_plant.models.fluid import pressure_rate
from hil_plant.models.friction import friction_force
from hil_plant.models.relief import relief_flow
from hil_plant.models.valve import clip, four_way_flows, supply_flow

PA_PER_BAR = 1.0e5
CAVITATION_FLOOR_PA = 0.5e5  # pressures are projected to >= -0.5 bar gauge: the oil cannot hold more tension


@dataclass(frozen=True)
class CylinderParams(ModelParams):
    """Parameters of the cylinder plant, SI units in the names (Hancu 2005 values as defaults)."""

    valve_tau_s: float = 2.3e-3
    valve_rated_flow_m3_s: float = 10.0 / 60000.0
    valve_rated_dp_Pa: float = 35.0e5
    valve_null_leak_m3_s_Pa: float = 1.0e-13
    A1_m2: float = 200.0e-6
    A2_m2: float = 78.0e-6
    stroke_m: float = 0.200
    V01_m3: float = 80.0e-6
    V02_m3: float = 80.0e-6
    bulk_modulus_Pa: float = 1.5e9
    K1_m3_s_Pa: float = 0.0
    supply_volume_m3: float = 0.1e-3
    pump_flow_m3_s: float = 3.8 / 60000.0
    relief_crack_Pa: float = 57.0e5
    relief_override_Pa: float = 3.0e5
    p_tank_Pa: float = 0.0
    coulomb_N: float = 15.0
    viscous_Ns_m: float = 150.0
    friction_v_reg_m_s: float = 5.0e-3
    end_stop_stiffness_N_m: float = 1.0e7
    end_stop_damping_Ns_m: float = 2.0e4
    end_stop_width_m: float = 1.0e-4
    orifice_dp_lam_Pa: float = 1.0e4
    p_cavitation_Pa: float = 0.5e5
    initial_position_m: float = 0.1
    pid_enabled: bool = False
    pid_kp_pct_per_mm: float = 4.0
    pid_ki_pct_per_mm_s: float = 10.0
    pid_kd_pct_s_per_mm: float = 0.05
    pid_deriv_tau_s: float = 2.0e-3
    pid_tracking_s: float = 0.05

    BOUNDS: ClassVar[dict[str, tuple[float, float]]] = {
        "valve_tau_s": (1e-5, 1.0),
        "valve_rated_flow_m3_s": (1e-7, 1e-1),
        "valve_rated_dp_Pa": (1e4, 1e8),
        "valve_null_leak_m3_s_Pa": (0.0, 1e-8),
        "A1_m2": (1e-7, 1.0),
        "A2_m2": (1e-7, 1.0),
        "stroke_m": (1e-3, 10.0),
        "V01_m3": (1e-9, 1.0),
        "V02_m3": (1e-9, 1.0),
        "bulk_modulus_Pa": (1e6, 1e11),
        "K1_m3_s_Pa": (0.0, 1e-8),
        "supply_volume_m3": (1e-9, 1.0),
        "pump_flow_m3_s": (0.0, 1e-1),
        "relief_crack_Pa": (1e4, 1e8),
        "relief_override_Pa": (1e3, 1e7),
        "p_tank_Pa": (0.0, 1e7),
        "coulomb_N": (0.0, 1e6),
        "viscous_Ns_m": (0.0, 1e7),
        "friction_v_reg_m_s": (1e-7, 1.0),
        "end_stop_stiffness_N_m": (1e3, 1e10),
        "end_stop_damping_Ns_m": (0.0, 1e8),
        "end_stop_width_m": (1e-8, 1e-2),
        "orifice_dp_lam_Pa": (1.0, 1e6),
        "p_cavitation_Pa": (1e2, 1e6),
        "initial_position_m": (0.0, 10.0),
        "pid_kp_pct_per_mm": (0.0, 1e4),
        "pid_ki_pct_per_mm_s": (0.0, 1e5),
        "pid_kd_pct_s_per_mm": (0.0, 1e3),
        "pid_deriv_tau_s": (1e-5, 10.0),
        "pid_tracking_s": (1e-4, 100.0),
    }

    def relation_problems(self) -> list[tuple[str, str]]:
        found: list[tuple[str, str]] = []
        if self.A2_m2 >= self.A1_m2:
            found.append(("A2_m2", f"annulus area {self.A2_m2:g} must be below bore area {self.A1_m2:g}"))
        if self.initial_position_m > self.stroke_m:
            found.append(
                (
                    "initial_position_m",
                    f"{self.initial_position_m:g} m is beyond the stroke {self.stroke_m:g} m",
                )
            )
        if self.relief_crack_Pa <= self.p_tank_Pa:
            found.append(("relief_crack_Pa", "relief cracking pressure must be above tank pressure"))
        return found


_TAU = CylinderParams.index("valve_tau_s")
_QN = CylinderParams.index("valve_rated_flow_m3_s")
_DPN = CylinderParams.index("valve_rated_dp_Pa")
_GLEAK = CylinderParams.index("valve_null_leak_m3_s_Pa")
_A1 = CylinderParams.index("A1_m2")
_A2 = CylinderParams.index("A2_m2")
_STROKE = CylinderParams.index("stroke_m")
_V01 = CylinderParams.index("V01_m3")
_V02 = CylinderParams.index("V02_m3")
_BETA = CylinderParams.index("bulk_modulus_Pa")
_K1 = CylinderParams.index("K1_m3_s_Pa")
_VS = CylinderParams.index("supply_volume_m3")
_QS = CylinderParams.index("pump_flow_m3_s")
_CRACK = CylinderParams.index("relief_crack_Pa")
_OVERRIDE = CylinderParams.index("relief_override_Pa")
_PT = CylinderParams.index("p_tank_Pa")
_FC = CylinderParams.index("coulomb_N")
_VISC = CylinderParams.index("viscous_Ns_m")
_VREG = CylinderParams.index("friction_v_reg_m_s")
_KSTOP = CylinderParams.index("end_stop_stiffness_N_m")
_DSTOP = CylinderParams.index("end_stop_damping_Ns_m")
_WSTOP = CylinderParams.index("end_stop_width_m")
_DPLAM = CylinderParams.index("orifice_dp_lam_Pa")
_PCAV = CylinderParams.index("p_cavitation_Pa")
_PID_ON = CylinderParams.index("pid_enabled")
_KP = CylinderParams.index("pid_kp_pct_per_mm")
_KI = CylinderParams.index("pid_ki_pct_per_mm_s")
_KD = CylinderParams.index("pid_kd_pct_s_per_mm")
_TAU_D = CylinderParams.index("pid_deriv_tau_s")
_TT = CylinderParams.index("pid_tracking_s")


@njit(cache=False)
def _valve_coefficient(p: FloatArray) -> float:
    return p[_QN] / math.sqrt(p[_DPN])


@njit(cache=False)
def built_in_pid(
    position_m: float,
    setpoint_mm: float,
    integral_mm_s: float,
    filtered_mm: float,
    kp_pct_per_mm: float,
    ki_pct_per_mm_s: float,
    kd_pct_s_per_mm: float,
    deriv_tau_s: float,
    tracking_s: float,
) -> tuple[float, float, float]:
    """The built-in position PID (module docstring): valve command in %, and the rates of its
    integral state (with back-calculation anti-windup) and of its filtered position."""
    y_mm = 1000.0 * position_m
    error_mm = setpoint_mm - y_mm
    # derivative on the measurement, filtered: no kick on a setpoint step
    rate_mm_s = (y_mm - filtered_mm) / deriv_tau_s
    unsaturated = kp_pct_per_mm * error_mm + ki_pct_per_mm_s * integral_mm_s - kd_pct_s_per_mm * rate_mm_s
    command_pct = clip(unsaturated, -100.0, 100.0)
    windup = 0.0
    if ki_pct_per_mm_s > 0.0:
        windup = (command_pct - unsaturated) / (ki_pct_per_mm_s * tracking_s)
    return command_pct, error_mm + windup, rate_mm_s


# ------------------------------------------------------------------------------------------------
# The sites where effects attach (hil_plant.models.compose): each identity is the paper's equation.


def _drive_command(command_pct: float, x: FloatArray, u: FloatArray, p: FloatArray) -> float:
    """site drive_command: the valve command the drive electronics pass on, %."""
    return command_pct


def _spool_lag(tau_s: float, p: FloatArray) -> float:
    """site spool_lag: the spool's first-order time constant, s."""
    return tau_s


def _spool_rate(rate_1_s: float, p: FloatArray) -> float:
    """site spool_rate: the spool's speed, fraction of full travel per second (eq. 8 unbounded)."""
    return rate_1_s


def _valve_opening(opening_frac: float, p: FloatArray) -> float:
    """site valve_opening: the spool opening the metering edges see, fraction of full travel."""
    return opening_frac


def _supply_pressure(
    p_supply_Pa: float, conductance: float, p_fed_Pa: float, dp_lam_Pa: float, x: FloatArray, p: FloatArray
) -> float:
    """site supply_pressure: the pressure the valve's P port sees, Pa (ps), its open metering edge
    of conductance K x feeding the port at ``p_fed_Pa``."""
    return p_supply_Pa


def _leakage_conductances(
    g_null_m3_s_Pa: float, k_cross_m3_s_Pa: float, p: FloatArray
) -> tuple[float, float]:
    """site leakage_conductances: the valve's null leakage and the piston's cross-port leakage."""
    return g_null_m3_s_Pa, k_cross_m3_s_Pa


def _cross_leakage(k_cross_m3_s_Pa: float, p_a_Pa: float, p_b_Pa: float, p: FloatArray) -> float:
    """site cross_leakage: the flow past the piston from side A to side B, m^3/s (laminar, eq. 5)."""
    return k_cross_m3_s_Pa * (p_a_Pa - p_b_Pa)


def _port_stiffness(stiffness_Pa: float, p_gauge_Pa: float, p: FloatArray) -> float:
    """site port_stiffness: the oil's bulk modulus at a pressure, Pa."""
    return stiffness_Pa


def _supply_stiffness(stiffness_Pa_m3: float, p_supply_Pa: float, p: FloatArray) -> float:
    """site supply_stiffness: the supply node's stiffness over its volume, Pa/m^3 (eps_eff / Vs)."""
    return stiffness_Pa_m3


def _pump_flow(q_m3_s: float, p_supply_Pa: float, p: FloatArray) -> float:
    """site pump_flow: the flow the pump delivers into the supply volume at the supply pressure it
    works against, m^3/s."""
    return q_m3_s


def _friction_excess(velocity_m_s: float, x: FloatArray, p: FloatArray) -> float:
    """site friction_excess: friction force beyond Coulomb and viscous, N."""
    return 0.0


def _load_reaction(x: FloatArray, p: FloatArray) -> float:
    """site load_reaction: a force of the driven load beyond the commanded one, N."""
    return 0.0


def _effect_states(x: FloatArray, u: FloatArray, p: FloatArray, dxdt: FloatArray) -> None:
    """site effect_states: the derivatives of the states effects add (none on the bare rig)."""


# the templates call the sites by these names; compose() binds each to an effect's form or to the
# identity above
site_drive_command = _drive_command
site_spool_lag = _spool_lag
site_spool_rate = _spool_rate
site_valve_opening = _valve_opening
site_supply_pressure = _supply_pressure
site_leakage_conductances = _leakage_conductances
site_cross_leakage = _cross_leakage
site_port_stiffness = _port_stiffness
site_pump_flow = _pump_flow
site_supply_stiffness = _supply_stiffness
site_friction_excess = _friction_excess
site_load_reaction = _load_reaction
site_effect_states = _effect_states


def cylinder_derivative(x: FloatArray, u: FloatArray, p: FloatArray, dxdt: FloatArray) -> None:
    """dx/dt of the cylinder plant into ``dxdt`` (module docstring)."""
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
    command_pct = site_drive_command(command_pct, x, u, p)
    dxdt[0] = site_spool_rate(
        (clip(command_pct, -100.0, 100.0) / 100.0 - spool) / site_spool_lag(p[_TAU], p), p
    )

    opening = site_valve_opening(clip(spool, -1.0, 1.0), p)
    coefficient = _valve_coefficient(p)
    # the P port: the metering edge open to A (x >= 0) or to B
    p_fed = p1 if opening >= 0.0 else p2
    p_port = site_supply_pressure(ps, abs(opening) * coefficient, p_fed, p[_DPLAM], x, p)
    q_a, q_b = four_way_flows(opening, coefficient, p_port, p[_PT], p1, p2, p[_DPLAM])
    g_leak, k_cross = site_leakage_conductances(p[_GLEAK], p[_K1], p)
    leak_a = g_leak * (p_port - p1) - g_leak * (p1 - p[_PT])
    leak_b = g_leak * (p_port - p2) - g_leak * (p2 - p[_PT])
    q_from_supply = supply_flow(opening, coefficient, p_port, p1, p2, p[_DPLAM]) + g_leak * (
        2.0 * p_port - p1 - p2
    )
    cross_leak = site_cross_leakage(k_cross, p1, p2, p)
    vol_1, vol_2 = chamber_volumes(y, p[_V01], p[_V02], p[_A1], p[_A2], p[_STROKE])
    beta_1 = site_port_stiffness(p[_BETA], p1, p)
    beta_2 = site_port_stiffness(p[_BETA], p2, p)
    beta_s = site_port_stiffness(p[_BETA], ps, p)
    dxdt[3] = pressure_rate(beta_1 / vol_1, p1, p[_PCAV], q_a + leak_a - p[_A1] * v - cross_leak)
    dxdt[4] = pressure_rate(beta_2 / vol_2, p2, p[_PCAV], -q_b + leak_b + p[_A2] * v + cross_leak)
    q_relief = relief_flow(ps, p[_CRACK], p[_OVERRIDE], p[_QS])
    dxdt[5] = pressure_rate(
        site_supply_stiffness(beta_s / p[_VS], ps, p),
        ps,
        p[_PCAV],
        site_pump_flow(p[_QS], ps, p) - q_relief - q_from_supply,
    )

    force = (
        p1 * p[_A1]
        - p2 * p[_A2]
        - friction_force(v, p[_FC], p[_VISC], p[_VREG], 0.0, 0.0)
        - site_friction_excess(v, x, p)
        - site_load_reaction(x, p)
        - u[2]
        + end_stop_force(y, v, p[_STROKE], p[_KSTOP], p[_DSTOP], p[_WSTOP])
    )
    dxdt[1] = v
    dxdt[2] = force / u[1]
    site_effect_states(x, u, p, dxdt)


def cylinder_outputs(x: FloatArray, u: FloatArray, p: FloatArray, y: FloatArray) -> None:
    """Canonical readings of the cylinder plant into ``y`` (order of CYLINDER.output_names)."""
    y[0] = 100.0 * x[0]
    y[1] = x[3] / PA_PER_BAR
    y[2] = x[4] / PA_PER_BAR
    y[3] = x[5] / PA_PER_BAR
    y[4] = 1000.0 * x[1]
    y[5] = 1000.0 * x[2]


SITES = (
    Site("drive_command", _drive_command),
    Site("spool_lag", _spool_lag),
    Site("spool_rate", _spool_rate),
    Site("valve_opening", _valve_opening),
    Site("supply_pressure", _supply_pressure),
    # the rig quantities the leakage effect acts on (hil_plant.effects.leakage_change.ACTS_ON)
    Site(
        "leakage_conductances",
        _leakage_conductances,
        params={"G_NULL": "valve_null_leak_m3_s_Pa", "K_CROSS": "K1_m3_s_Pa"},
    ),
    Site("cross_leakage", _cross_leakage, params={"DP_LAM": "orifice_dp_lam_Pa"}),
    Site("port_stiffness", _port_stiffness, params={"BULK_OIL": "bulk_modulus_Pa"}),
    Site("pump_flow", _pump_flow),
    Site("supply_stiffness", _supply_stiffness, params={"P_SET": "relief_crack_Pa"}),
    Site("friction_excess", _friction_excess, params={"V_REG": "friction_v_reg_m_s", "COULOMB": "coulomb_N"}),
    Site("load_reaction", _load_reaction),
    Site("effect_states", _effect_states, states={"SPEED_STATE": "velocity_m_s"}, chain=True),
)


def _cylinder_initial_guess(params: ModelParams, u: FloatArray) -> FloatArray:
    assert isinstance(params, CylinderParams)
    ps = params.relief_crack_Pa
    # at rest the rod-side pressure balances the bore side: p2 = p1 A1 / A2
    p1 = 0.3 * ps
    p2 = min(p1 * params.A1_m2 / params.A2_m2, ps)
    y0 = params.initial_position_m
    spool = float(np.clip(u[0], -100.0, 100.0)) / 100.0
    return np.array([spool, y0, 0.0, p1, p2, ps, 0.0, 1000.0 * y0], dtype=np.float64)


_BASE = PlantModel(
    name="cylinder",
    paper="Hancu, Maties, Balan (2005), COMEC 2005, Brasov",
    params_type=CylinderParams,
    state_names=(
        "spool_frac",
        "position_m",
        "velocity_m_s",
        "p1_Pa",
        "p2_Pa",
        "ps_Pa",
        "pid_integral",
        "pid_filter_mm",
    ),
    state_scales=(0.1, 0.01, 0.01, 1.0e5, 1.0e5, 1.0e5, 1.0, 1.0),
    input_names=("valve_cmd_pct", "load_mass_kg", "load_force_N", "position_setpoint_mm"),
    input_defaults=(0.0, 1.0, 0.0, 100.0),
    input_limits=((-100.0, 100.0), (0.01, 1.0e4), (-1.0e6, 1.0e6), (-1.0e4, 1.0e4)),
    output_names=("spool_pos_pct", "p_a_bar", "p_b_bar", "p_supply_bar", "position_mm", "velocity_mm_s"),
    derivative=None,  # compiled by compose() from the templates above
    outputs=None,
    initial_guess=_cylinder_initial_guess,
    steady_free=(True, False, True, True, True, True, False, False),
    jacobian_rows=(
        (0, 3, 4, 5),  # spool -> spool, both chambers, supply
        (0, 2, 3, 4, 6, 7),  # position -> PID, end stop force, chamber volumes
        (1, 2, 3, 4),  # velocity -> position, friction, chambers
        (2, 3, 4, 5),  # p1 -> force, chambers (K1), supply leakage
        (2, 3, 4, 5),  # p2
        (0, 3, 4, 5),  # ps -> orifices, supply; spool row kept for the built-in PID's coupling
        (0, 6),  # PID integral -> spool command, anti-windup
        (0, 6, 7),  # PID filter -> spool command, anti-windup, itself
    ),
    state_lower_bounds=(
        -math.inf,
        -math.inf,
        -math.inf,
        -CAVITATION_FLOOR_PA,
        -CAVITATION_FLOOR_PA,
        -CAVITATION_FLOOR_PA,
        -math.inf,
        -math.inf,
    ),
)

#: The cylinder equations as templates over their sites: the bare rig and every model with effects
#: attached (hil_plant.rigs.cylinder.effects) are composed from it.
TEMPLATE = Template(
    base=_BASE,
    sites=SITES,
    functions={"derivative": cylinder_derivative, "outputs": cylinder_outputs},
)

#: The bare cylinder rig: every site at its identity.
CYLINDER = compose(TEMPLATE).model
