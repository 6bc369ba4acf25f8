"""Plant ``hst``: servo-valve -> fixed-displacement axial piston motor -> loading pump (Dasgupta,
Watton, Pan 2006, eqs. 3.1-3.8 and 5.2).

States x (units)::

    0 spool_mA        spool position as its current equivalent, mA (travel = ksv * x, mm)
    1 spool_rate_mA_s its rate, mA/s
    2 Pmi_Pa          motor inlet pressure
    3 Pmo_Pa          motor outlet pressure
    4 omega_rad_s     shaft speed (motor and pump are coupled: wm = wp)
    5 angle_rad       shaft angle
    6 Ppp_Pa          loading pump plenum pressure

Inputs u: ``valve_current_mA`` (isv), ``load_resistance_Nsm5`` (Rpl).

Equations::

    spool (eq. 3.3):      x'' = wn^2 (i_sat - x) - 2 zeta wn x',   i_sat = clip(i, +-i_rated)
    valve (eqs. 3.1-3.2): V1 = kf x g(Psupl - Pmi), V2 = kf x g(Pmo - Ps) for x >= 0, and the crossed
                          paths for x < 0 (``hil_plant.models.valve``); g = regularised sqrt
    ports (eqs. 3.4-3.5): Pmi' = Kpm (V1 - Pmi/Rlkg - (Pmi-Pmo)/Ripl - Dm w)
                          Pmo' = Kpm ((Pmi-Pmo)/Ripl + Dm w - Pmo/Rlkg - V2)
    shaft (eqs. 3.6-3.7): J w' = (Pmi - Pmo) Dm - Tst tanh(w/w_s) - Rl w - Dp (Ppp - Pbp)
    pump  (eq. 3.8, 5.2): Ppp' = Kpp (Dp w - (Ppp - Pbp)/Rpl)

Sites where effects attach (``hil_plant.models.compose``; the effects in ``hil_plant.rigs.hst.effects``),
each written below as its identity, the paper's term: drive_command (i), spool_dynamics (wn, zeta),
valve_opening (x), valve_port_pressures (the pressures V1, V2 meter against), supply_pressure
(Psupl), leakage (the three leak flows), displacement (Dm), port_stiffness (Kpm, Kpp), port_flows
(the flows into the port volumes), friction_excess and load_reaction (torques beyond eq. 3.6),
load_flow (Vpl of eq. 5.2) and effect_states (the derivatives of states effects add).

Outputs (canonical names): spool_pos_mA, p_motor_in_bar, p_motor_out_bar, p_pump_bar, speed_rad_s,
angle_rad, flow_in_lpm (V1), flow_out_lpm (V2), torque_load_Nm (Dp (Ppp - Pbp), the load torque Tl of
eq. 3.15).

Choices where the paper is silent (each also stated in configs/hst_dasgupta2006.yaml):

- kf = 1.04e-8 is taken in m^3/s per (mA sqrt(Pa)), the spool carried in mA: with ksv = 0.03 mm/mA
  and the spool in metres the paper's speeds (50 and 85 rad/s at 3-8 mA, Figs. 7-9) are unreachable;
  with the spool in mA they follow.
- Spool wn = 2 pi 100 rad/s, zeta = 0.7: the Dowty 4551 class of two-stage valve (about 100 Hz at
  -90 deg). The paper's start time of 0.01 s without dead band (sec. 5.3.5) bounds the valve's lag
  from above: a 100 Hz, 0.7 valve reaches 63 % of a step in about 2.5 ms.
- Boost pressure Pbp = 10 bar, a usual charge pressure. It sets only the level of Ppp: the torque the
  pump takes, Dp (Ppp - Pbp) = Dp^2 Rpl w at steady state, does not depend on it.
- Rated current 15 mA (the command is clipped there), the laminar region of the orifice below 0.1 bar,
  cavitation below about 0.5 bar (``hil_plant.models.fluid``), the Coulomb regularisation speed
  0.05 rad/s (``hil_plant.models.friction``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from hil_plant.models.base import FloatArray, ModelParams, PlantModel
from hil_plant.models.compose import Site, Template, compose
from hil_plant.models.fluid import pressure_rate
from hil_plant.models.friction import friction_force
from hil_plant.models.motor import displacement_torque, motor_leakages
from hil_plant.models.relief import loading_valve_flow
from hil_plant.models.valve import clip, dead_band, four_way_flows, supply_flow

PA_PER_BAR = 1.0e5
CAVITATION_FLOOR_PA = 0.5e5  # pressures are projected to >= -0.5 bar gauge: the oil cannot hold more tension
M3S_TO_LPM = 6.0e4


@dataclass(frozen=True)
class HstParams(ModelParams):
    """Parameters of the hst plant, SI units in the names (Dasgupta 2006 values as defaults)."""

    kf_m3_s_per_mA_sqrtPa: float = 1.04e-8
    ksv_mm_per_mA: float = 0.03
    spool_wn_rad_s: float = 2.0 * math.pi * 100.0
    spool_zeta: float = 0.7
    rated_current_mA: float = 15.0
    Psupl_Pa: float = 100.0e5
    Ptank_Pa: float = 0.0
    Pbp_Pa: float = 10.0e5
    Rlkg_Nsm5: float = 1.5e12
    Ripl_Nsm5: float = 3.2e12
    Rl_Nms_rad: float = 0.01146
    Tst_Nm: float = 2.5
    friction_v_reg_rad_s: float = 0.05
    J_kgm2: float = 0.014
    Dm_m3_rad: float = 1.68e-6
    Dp_m3_rad: float = 1.68e-6
    Kpm_Nm5: float = 1.0e14
    Kpp_Nm5: float = 1.0e14
    orifice_dp_lam_Pa: float = 1.0e4
    p_cavitation_Pa: float = 0.5e5
    dead_band_enabled: bool = False
    dead_band_mA: float = 1.0
    load_valve_nonlinear: bool = False
    load_valve_crack_Pa: float = 5.0e5

    BOUNDS: ClassVar[dict[str, tuple[float, float]]] = {
        "kf_m3_s_per_mA_sqrtPa": (1e-12, 1e-5),
        "ksv_mm_per_mA": (1e-6, 10.0),
        "spool_wn_rad_s": (1.0, 1e5),
        "spool_zeta": (0.01, 10.0),
        "rated_current_mA": (0.1, 1000.0),
        "Psupl_Pa": (1e5, 1e8),
        "Ptank_Pa": (0.0, 1e7),
        "Pbp_Pa": (0.0, 1e8),
        "Rlkg_Nsm5": (1e8, 1e20),
        "Ripl_Nsm5": (1e8, 1e20),
        "Rl_Nms_rad": (0.0, 100.0),
        "Tst_Nm": (0.0, 1000.0),
        "friction_v_reg_rad_s": (1e-6, 10.0),
        "J_kgm2": (1e-6, 100.0),
        "Dm_m3_rad": (1e-9, 1e-2),
        "Dp_m3_rad": (1e-9, 1e-2),
        "Kpm_Nm5": (1e10, 1e16),
        "Kpp_Nm5": (1e10, 1e16),
        "orifice_dp_lam_Pa": (1.0, 1e6),
        "p_cavitation_Pa": (1e2, 1e6),
        "dead_band_mA": (0.0, 100.0),
        "load_valve_crack_Pa": (0.0, 1e8),
    }

    def relation_problems(self) -> list[tuple[str, str]]:
        found: list[tuple[str, str]] = []
        if self.Psupl_Pa <= self.Pbp_Pa:
            found.append(("Psupl_Pa", f"supply {self.Psupl_Pa:g} Pa must be above boost {self.Pbp_Pa:g} Pa"))
        if self.Psupl_Pa <= self.Ptank_Pa:
            found.append(("Psupl_Pa", f"supply {self.Psupl_Pa:g} Pa must be above tank {self.Ptank_Pa:g} Pa"))
        return found


_KF = HstParams.index("kf_m3_s_per_mA_sqrtPa")
_WN = HstParams.index("spool_wn_rad_s")
_ZETA = HstParams.index("spool_zeta")
_IRATED = HstParams.index("rated_current_mA")
_PSUP = HstParams.index("Psupl_Pa")
_PTANK = HstParams.index("Ptank_Pa")
_PBP = HstParams.index("Pbp_Pa")
_RLKG = HstParams.index("Rlkg_Nsm5")
_RIPL = HstParams.index("Ripl_Nsm5")
_RL = HstParams.index("Rl_Nms_rad")
_TST = HstParams.index("Tst_Nm")
_VREG = HstParams.index("friction_v_reg_rad_s")
_J = HstParams.index("J_kgm2")
_DM = HstParams.index("Dm_m3_rad")
_DP = HstParams.index("Dp_m3_rad")
_KPM = HstParams.index("Kpm_Nm5")
_KPP = HstParams.index("Kpp_Nm5")
_DPLAM = HstParams.index("orifice_dp_lam_Pa")
_PCAV = HstParams.index("p_cavitation_Pa")
_DB_ON = HstParams.index("dead_band_enabled")
_DB = HstParams.index("dead_band_mA")
_NL_ON = HstParams.index("load_valve_nonlinear")
_CRACK = HstParams.index("load_valve_crack_Pa")


# ------------------------------------------------------------------------------------------------
# The sites where effects attach (hil_plant.models.compose): each identity is the paper's equation.
# A site's arguments are what an effect there needs; numba inlines the identities.


def _drive_command(current_mA: float, x: FloatArray, u: FloatArray, p: FloatArray) -> float:
    """site drive_command: the current the amplifier drives into the valve coil, mA."""
    return current_mA


def _spool_dynamics(wn_rad_s: float, zeta: float, p: FloatArray) -> tuple[float, float]:
    """site spool_dynamics: the spool's natural frequency and damping (eq. 3.3)."""
    return wn_rad_s, zeta


def _valve_opening(opening_mA: float, p: FloatArray) -> float:
    """site valve_opening: the spool opening the metering edges see, mA."""
    return opening_mA


def _valve_port_pressures(x: FloatArray, p: FloatArray) -> tuple[float, float]:
    """site valve_port_pressures: the pressures at the valve's ports A and B (the motor's ports)."""
    return x[2], x[3]


def _supply_pressure(
    p_supply_Pa: float, conductance: float, p_fed_Pa: float, dp_lam_Pa: float, x: FloatArray, p: FloatArray
) -> float:
    """site supply_pressure: the pressure the valve's supply port sees (Psupl, eq. 3.1)."""
    return p_supply_Pa


def _leakage(p_in_Pa: float, p_out_Pa: float, p: FloatArray) -> tuple[float, float, float]:
    """site leakage: external (inlet, outlet) and cross-port leakage of the motor (eqs. 3.4-3.5)."""
    return motor_leakages(p_in_Pa, p_out_Pa, p[_RLKG], p[_RIPL])


def _port_relief(p_in_Pa: float, p_out_Pa: float, p: FloatArray) -> float:
    """site port_relief: flow from the motor's inlet to its outlet through relief valves across its
    ports, m^3/s (none in the paper: its motor has no reliefs)."""
    return 0.0


def _displacement(displacement_m3_rad: float, x: FloatArray, u: FloatArray, p: FloatArray) -> float:
    """site displacement: the motor's displacement at the shaft's angle, m^3/rad."""
    return displacement_m3_rad


def _port_stiffness(stiffness_Nm5: float, p_gauge_Pa: float, p: FloatArray) -> float:
    """site port_stiffness: the oil column's stiffness (Kpm, Kpp) at a pressure, N/m^5."""
    return stiffness_Nm5


def _port_flows(
    x: FloatArray, p: FloatArray, q_in: float, q_out: float, dxdt: FloatArray
) -> tuple[float, float, float]:
    """site port_flows: the flows into the motor's inlet and out of its outlet volume, and the
    share of the port volume they charge (1: the whole lumped volume of eqs. 3.4-3.5)."""
    return q_in, q_out, 1.0


def _friction_excess(omega_rad_s: float, x: FloatArray, p: FloatArray) -> float:
    """site friction_excess: friction torque beyond Coulomb and viscous (eq. 3.6), N m."""
    return 0.0


def _load_reaction(x: FloatArray, p: FloatArray) -> float:
    """site load_reaction: a torque of the driven load beyond the pump's, N m."""
    return 0.0


def _load_flow(
    dp_Pa: float, resistance_Nsm5: float, nonlinear: bool, crack_Pa: float, p: FloatArray
) -> float:
    """site load_flow: the loading valve's flow at its pressure drop (eq. 5.2)."""
    return loading_valve_flow(dp_Pa, resistance_Nsm5, nonlinear, crack_Pa)


def _effect_states(x: FloatArray, u: FloatArray, p: FloatArray, dxdt: FloatArray) -> None:
    """site effect_states: the derivatives of the states effects add (none on the bare rig)."""


# the templates call the sites by these names; compose() binds each to an effect's form or to the
# identity above
site_drive_command = _drive_command
site_spool_dynamics = _spool_dynamics
site_valve_opening = _valve_opening
site_valve_port_pressures = _valve_port_pressures
site_supply_pressure = _supply_pressure
site_leakage = _leakage
site_port_relief = _port_relief
site_displacement = _displacement
site_port_stiffness = _port_stiffness
site_port_flows = _port_flows
site_friction_excess = _friction_excess
site_load_reaction = _load_reaction
site_load_flow = _load_flow
site_effect_states = _effect_states


def valve_metering(x: FloatArray, p: FloatArray) -> tuple[float, float, float, float]:
    """What the valve's metering edges see: (opening mA, supply pressure, port A, port B pressures)."""
    opening = x[0]
    if p[_DB_ON] > 0.5:
        opening = dead_band(opening, p[_DB])
    opening = site_valve_opening(opening, p)
    p_a, p_b = site_valve_port_pressures(x, p)
    # the supply feeds port A for x >= 0, port B for x < 0 (Dasgupta eqs. 3.1-3.2 crossed)
    p_fed = p_a if opening >= 0.0 else p_b
    p_supply = site_supply_pressure(p[_PSUP], abs(opening) * p[_KF], p_fed, p[_DPLAM], x, p)
    return opening, p_supply, p_a, p_b


def valve_port_flows(x: FloatArray, p: FloatArray) -> tuple[float, float]:
    """(V1, V2) of eqs. 3.1-3.2 at the valve's ports, m^3/s."""
    opening, p_supply, p_a, p_b = valve_metering(x, p)
    return four_way_flows(opening, p[_KF], p_supply, p[_PTANK], p_a, p_b, p[_DPLAM])


def valve_supply_flow(x: FloatArray, p: FloatArray) -> float:
    """The flow the valve draws from its supply port, m^3/s (what a supply effect must deliver)."""
    opening, p_supply, p_a, p_b = valve_metering(x, p)
    return supply_flow(opening, p[_KF], p_supply, p_a, p_b, p[_DPLAM])


def hst_derivative(x: FloatArray, u: FloatArray, p: FloatArray, dxdt: FloatArray) -> None:
    """dx/dt of the hst plant into ``dxdt`` (module docstring)."""
    wn, zeta = site_spool_dynamics(p[_WN], p[_ZETA], p)
    current_mA = site_drive_command(u[0], x, u, p)
    current_mA = clip(current_mA, -p[_IRATED], p[_IRATED])
    dxdt[0] = x[1]
    dxdt[1] = wn * wn * (current_mA - x[0]) - 2.0 * zeta * wn * x[1]

    p_in, p_out, omega, p_pump = x[2], x[3], x[4], x[6]
    q_in, q_out = valve_port_flows(x, p)
    leak_in, leak_out, leak_cross = site_leakage(p_in, p_out, p)
    # a relief across the ports passes beside the cross-port leakage (0.0 on the bare rig)
    leak_cross = leak_cross + site_port_relief(p_in, p_out, p)
    displacement = site_displacement(p[_DM], x, u, p)
    displacement_flow = displacement * omega
    k_in = site_port_stiffness(p[_KPM], p_in, p)
    k_out = site_port_stiffness(p[_KPM], p_out, p)
    pcav = p[_PCAV]
    q_port_in, q_port_out, share = site_port_flows(x, p, q_in, q_out, dxdt)
    dxdt[2] = pressure_rate(share * k_in, p_in, pcav, q_port_in - leak_in - leak_cross - displacement_flow)
    dxdt[3] = pressure_rate(
        share * k_out, p_out, pcav, leak_cross + displacement_flow - leak_out - q_port_out
    )

    torque = (
        displacement_torque(p_in, p_out, displacement)
        - friction_force(omega, p[_TST], p[_RL], p[_VREG], 0.0, 0.0)
        - site_friction_excess(omega, x, p)
        - displacement_torque(p_pump, p[_PBP], p[_DP])
        - site_load_reaction(x, p)
    )
    dxdt[4] = torque / p[_J]
    dxdt[5] = omega
    q_load = site_load_flow(p_pump - p[_PBP], u[1], p[_NL_ON] > 0.5, p[_CRACK], p)
    k_pump = site_port_stiffness(p[_KPP], p_pump, p)
    dxdt[6] = pressure_rate(k_pump, p_pump, pcav, p[_DP] * omega - q_load)
    site_effect_states(x, u, p, dxdt)


def hst_outputs(x: FloatArray, u: FloatArray, p: FloatArray, y: FloatArray) -> None:
    """Canonical readings of the hst plant into ``y`` (order of HST.output_names)."""
    q_in, q_out = valve_port_flows(x, p)
    y[0] = x[0]
    y[1] = x[2] / PA_PER_BAR
    y[2] = x[3] / PA_PER_BAR
    y[3] = x[6] / PA_PER_BAR
    y[4] = x[4]
    y[5] = x[5]
    y[6] = q_in * M3S_TO_LPM
    y[7] = q_out * M3S_TO_LPM
    y[8] = displacement_torque(x[6], p[_PBP], p[_DP])


SITES = (
    Site("drive_command", _drive_command),
    Site("spool_dynamics", _spool_dynamics),
    Site("valve_opening", _valve_opening, params={"VALVE_FULL": "rated_current_mA"}),
    Site(
        "valve_port_pressures",
        _valve_port_pressures,
        states={"PORT_A_STATE": "Pmi_Pa", "PORT_B_STATE": "Pmo_Pa"},
    ),
    Site("supply_pressure", _supply_pressure),
    Site("leakage", _leakage, params={"R_EXTERNAL": "Rlkg_Nsm5", "R_CROSS": "Ripl_Nsm5"}),
    Site("port_relief", _port_relief),
    Site("displacement", _displacement, states={"ANGLE_STATE": "angle_rad"}),
    Site("port_stiffness", _port_stiffness),
    Site(
        "port_flows",
        _port_flows,
        params={"PORT_STIFFNESS": "Kpm_Nm5", "P_CAVITATION": "p_cavitation_Pa"},
        states={"PORT_A_STATE": "Pmi_Pa", "PORT_B_STATE": "Pmo_Pa"},
    ),
    Site("friction_excess", _friction_excess, params={"V_REG": "friction_v_reg_rad_s", "COULOMB": "Tst_Nm"}),
    Site("load_reaction", _load_reaction),
    Site("load_flow", _load_flow, params={"DP_LAM": "orifice_dp_lam_Pa"}),
    Site(
        "effect_states",
        _effect_states,
        params={"P_SUPPLY": "Psupl_Pa"},
        states={"SPEED_STATE": "omega_rad_s"},
        chain=True,
    ),
)


def _hst_initial_guess(params: ModelParams, u: FloatArray) -> FloatArray:
    assert isinstance(params, HstParams)
    current = float(np.clip(u[0], -params.rated_current_mA, params.rated_current_mA))
    half = 0.5 * (params.Psupl_Pa + params.Ptank_Pa)
    return np.array([current, 0.0, half, half, 0.0, 0.0, params.Pbp_Pa], dtype=np.float64)


_BASE = PlantModel(
    name="hst",
    paper="Dasgupta, Watton, Pan (2006), Mechanism and Machine Theory 41, 262-282",
    params_type=HstParams,
    state_names=(
        "spool_mA",
        "spool_rate_mA_s",
        "Pmi_Pa",
        "Pmo_Pa",
        "omega_rad_s",
        "angle_rad",
        "Ppp_Pa",
    ),
    state_scales=(1.0, 1.0e3, 1.0e6, 1.0e6, 10.0, 1.0, 1.0e6),
    input_names=("valve_current_mA", "load_resistance_Nsm5"),
    input_defaults=(0.0, 5.0e9),
    input_limits=((-1000.0, 1000.0), (1.0e8, 1.0e14)),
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
    derivative=None,  # compiled by compose() from the templates above
    outputs=None,
    initial_guess=_hst_initial_guess,
    steady_free=(True, True, True, True, True, False, True),
    # spool -> rate, both port pressures; rate -> spool; Pmi, Pmo -> ports, shaft; shaft -> ports,
    # shaft, angle, plenum; plenum -> shaft, plenum; angle -> nothing
    jacobian_rows=((1, 2, 3), (0, 1), (2, 3, 4), (2, 3, 4), (2, 3, 4, 5, 6), (), (4, 6)),
    state_lower_bounds=(
        -math.inf,
        -math.inf,
        -CAVITATION_FLOOR_PA,
        -CAVITATION_FLOOR_PA,
        -math.inf,
        -math.inf,
        -CAVITATION_FLOOR_PA,
    ),
)

#: The hst equations as templates over their sites: the bare rig and every model with effects
#: attached (hil_plant.rigs.hst.effects) are composed from it.
TEMPLATE = Template(
    base=_BASE,
    sites=SITES,
    functions={
        "valve_metering": valve_metering,
        "valve_port_flows": valve_port_flows,
        "valve_supply_flow": valve_supply_flow,
        "derivative": hst_derivative,
        "outputs": hst_outputs,
    },
)

#: The bare hst rig: every site at its identity.
HST = compose(TEMPLATE).model
