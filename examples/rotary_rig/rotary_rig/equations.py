"""Rig ``rotary``: a servo-valve driving a vane-type rotary actuator against a torsion spring.

A small test stand of the kind used to qualify flap and valve actuators: a four-way servo-valve
feeds the two chambers of a limited-angle rotary actuator (a vane motor); its shaft turns an
inertia held by a torsion spring, so every angle has its holding pressure difference.

States x (units)::

    0 spool_frac      spool opening, -1..1 (first-order lag of the command)
    1 p_a_Pa          chamber A pressure (gauge); A turns the shaft positive
    2 p_b_Pa          chamber B pressure (gauge)
    3 omega_rad_s     shaft speed
    4 angle_rad       shaft angle from the spring's rest position

Input u: ``valve_cmd_pct`` (spool command, -100..100 % of full opening).

Equations::

    spool:    tau x_v' = clip(U / 100, -1, 1) - x_v          (tau at the site spool_lag)
    valve:    q_A, q_B = K_v x_v g(.)  four-way critically lapped bridge (hil_plant.models.valve),
              plus a laminar null leakage G_n from P to each port and from each port to T
    chambers: p_A' = E/V (q_A - D w - G_i (p_A - p_B))            (hil_plant.models.fluid: the
              p_B' = E/V (D w + G_i (p_A - p_B) - q_B)            stiffness collapses on cavitation)
    shaft:    J w' = D (p_A - p_B) - k theta - T_f(w),   T_f = T_c tanh(w / w_s) + c w
              (hil_plant.models.friction);  theta' = w

    K_v  valve flow coefficient per land, m^3/(s sqrt(Pa));  G_n null leakage per path, m^3/(s Pa)
    E    bulk modulus, Pa;  V chamber volume, m^3 (each, taken constant over the small stroke)
    D    vane displacement, m^3/rad;  G_i cross-port leakage past the vane, m^3/(s Pa)
    J    inertia, kg m^2;  k torsion spring, N m/rad;  T_c Coulomb torque, N m;  c viscous, N m s/rad

Sites (``hil_plant.models.compose``): ``spool_lag`` (tau), where the ``valve_dynamics`` effect of
hil_plant's library attaches (tau_eff = r_tau tau), and ``vane_leakage`` (G_i (p_A - p_B)), where
this package's own effect ``rotary_rig.vane_leakage`` attaches (``rotary_rig.effects``). The bare
rig is the templates with the sites at their identities.

Outputs: ``angle_deg``, ``speed_deg_s``, ``p_a_bar``, ``p_b_bar``, ``spool_pos_pct``.

Numbers (``rotary_spring.yaml``): a 5 cm^3/rad vane actuator at 100 bar (50 N m stall torque) on a
50 N m/rad spring, so full pressure holds about 57 degrees; a 10 l/min valve (35 bar per land) with
a 5 ms lag; 50 cm^3 per chamber of oil at 1.4 GPa: the oil column's resonance is near 60 Hz, the
spring's with the inertia near 11 Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from hil_plant.models.base import FloatArray, ModelParams, PlantModel
from hil_plant.models.compose import Site, Template, compose
from hil_plant.models.fluid import pressure_rate
from hil_plant.models.friction import friction_force
from hil_plant.models.valve import clip, four_way_flows

PA_PER_BAR = 1.0e5
DEG_PER_RAD = 180.0 / math.pi
CAVITATION_FLOOR_PA = 0.5e5  # pressures are projected to >= -0.5 bar gauge


@dataclass(frozen=True)
class RotaryParams(ModelParams):
    """Parameters of the rotary rig, SI units in the names."""

    valve_tau_s: float = 5.0e-3
    valve_flow_m3_s_sqrtPa: float = 8.9e-8
    valve_null_leak_m3_s_Pa: float = 1.0e-13
    supply_Pa: float = 100.0e5
    tank_Pa: float = 0.0
    orifice_dp_lam_Pa: float = 1.0e4
    displacement_m3_rad: float = 5.0e-6
    chamber_volume_m3: float = 5.0e-5
    bulk_modulus_Pa: float = 1.4e9
    p_cavitation_Pa: float = 0.5e5
    cross_leak_m3_s_Pa: float = 5.0e-13
    inertia_kgm2: float = 0.01
    spring_Nm_rad: float = 50.0
    coulomb_Nm: float = 0.5
    viscous_Nms_rad: float = 0.05
    friction_v_reg_rad_s: float = 0.01

    BOUNDS: ClassVar[dict[str, tuple[float, float]]] = {
        "valve_tau_s": (1e-5, 1.0),
        "valve_flow_m3_s_sqrtPa": (1e-12, 1e-4),
        "valve_null_leak_m3_s_Pa": (0.0, 1e-9),
        "supply_Pa": (1e5, 1e8),
        "tank_Pa": (0.0, 1e7),
        "orifice_dp_lam_Pa": (1.0, 1e6),
        "displacement_m3_rad": (1e-8, 1e-2),
        "chamber_volume_m3": (1e-7, 1e-1),
        "bulk_modulus_Pa": (1e7, 1e10),
        "p_cavitation_Pa": (1e2, 1e6),
        "cross_leak_m3_s_Pa": (0.0, 1e-8),
        "inertia_kgm2": (1e-6, 100.0),
        "spring_Nm_rad": (0.0, 1e6),
        "coulomb_Nm": (0.0, 1e4),
        "viscous_Nms_rad": (0.0, 1e4),
        "friction_v_reg_rad_s": (1e-6, 10.0),
    }

    def relation_problems(self) -> list[tuple[str, str]]:
        if self.supply_Pa <= self.tank_Pa:
            return [("supply_Pa", f"supply {self.supply_Pa:g} Pa must be above tank {self.tank_Pa:g} Pa")]
        return []


_I = RotaryParams.index
_TAU, _KV, _GN = _I("valve_tau_s"), _I("valve_flow_m3_s_sqrtPa"), _I("valve_null_leak_m3_s_Pa")
_PS, _PT, _DPLAM = _I("supply_Pa"), _I("tank_Pa"), _I("orifice_dp_lam_Pa")
_D, _V, _E = _I("displacement_m3_rad"), _I("chamber_volume_m3"), _I("bulk_modulus_Pa")
_PCAV = _I("p_cavitation_Pa")
_GI, _J, _K = _I("cross_leak_m3_s_Pa"), _I("inertia_kgm2"), _I("spring_Nm_rad")
_TC, _C, _VREG = _I("coulomb_Nm"), _I("viscous_Nms_rad"), _I("friction_v_reg_rad_s")


@njit(cache=False)
def _port_flows(x: FloatArray, p: FloatArray) -> tuple[float, float]:
    """(into A, out of B), m^3/s: the bridge and its null leakage."""
    p_a, p_b = x[1], x[2]
    q_a, q_b = four_way_flows(x[0], p[_KV], p[_PS], p[_PT], p_a, p_b, p[_DPLAM])
    q_a += p[_GN] * ((p[_PS] - p_a) - (p_a - p[_PT]))
    q_b -= p[_GN] * ((p[_PS] - p_b) - (p_b - p[_PT]))
    return q_a, q_b


def _spool_lag(tau_s: float, p: FloatArray) -> float:
    """site spool_lag: the spool's time constant, s."""
    return tau_s


def _vane_leakage(conductance_m3_s_Pa: float, p_a_Pa: float, p_b_Pa: float, p: FloatArray) -> float:
    """site vane_leakage: the cross-port flow past the vane, A to B, m^3/s (G_i (p_A - p_B))."""
    return conductance_m3_s_Pa * (p_a_Pa - p_b_Pa)


# the templates call the sites by these names; compose() binds each to an effect's form or the identity
site_spool_lag = _spool_lag
site_vane_leakage = _vane_leakage


def rotary_derivative(x: FloatArray, u: FloatArray, p: FloatArray, dxdt: FloatArray) -> None:
    """dx/dt of the rotary rig (module docstring)."""
    command = clip(u[0] / 100.0, -1.0, 1.0)
    dxdt[0] = (command - x[0]) / site_spool_lag(p[_TAU], p)
    p_a, p_b, omega, angle = x[1], x[2], x[3], x[4]
    q_a, q_b = _port_flows(x, p)
    stiffness = p[_E] / p[_V]
    vane_flow = p[_D] * omega
    cross = site_vane_leakage(p[_GI], p_a, p_b, p)
    dxdt[1] = pressure_rate(stiffness, p_a, p[_PCAV], q_a - vane_flow - cross)
    dxdt[2] = pressure_rate(stiffness, p_b, p[_PCAV], vane_flow + cross - q_b)
    torque = p[_D] * (p_a - p_b) - p[_K] * angle - friction_force(omega, p[_TC], p[_C], p[_VREG], 0.0, 0.0)
    dxdt[3] = torque / p[_J]
    dxdt[4] = omega


def rotary_outputs(x: FloatArray, u: FloatArray, p: FloatArray, y: FloatArray) -> None:
    """Readings, in the order of ROTARY.output_names."""
    y[0] = x[4] * DEG_PER_RAD
    y[1] = x[3] * DEG_PER_RAD
    y[2] = x[1] / PA_PER_BAR
    y[3] = x[2] / PA_PER_BAR
    y[4] = x[0] * 100.0


def _initial_guess(params: ModelParams, u: FloatArray) -> FloatArray:
    assert isinstance(params, RotaryParams)
    half = 0.5 * (params.supply_Pa + params.tank_Pa)
    spool = float(np.clip(u[0] / 100.0, -1.0, 1.0))
    return np.array([spool, half, half, 0.0, 0.0], dtype=np.float64)


_BASE = PlantModel(
    name="rotary",
    paper="examples/rotary_rig: a servo-valve, a vane rotary actuator and a torsion spring",
    params_type=RotaryParams,
    state_names=("spool_frac", "p_a_Pa", "p_b_Pa", "omega_rad_s", "angle_rad"),
    state_scales=(1.0, 1.0e6, 1.0e6, 1.0, 0.1),
    input_names=("valve_cmd_pct",),
    input_defaults=(0.0,),
    input_limits=((-1000.0, 1000.0),),
    output_names=("angle_deg", "speed_deg_s", "p_a_bar", "p_b_bar", "spool_pos_pct"),
    derivative=None,  # compiled by compose() from the templates above
    outputs=None,
    initial_guess=_initial_guess,
    # the spring gives every state a definite rest: the angle is solved for too
    steady_free=(True, True, True, True, True),
    # spool -> spool, both chambers; a chamber -> both chambers, shaft; shaft -> chambers, shaft,
    # angle; angle -> shaft
    jacobian_rows=((0, 1, 2), (1, 2, 3), (1, 2, 3), (1, 2, 3, 4), (3,)),
    state_lower_bounds=(-math.inf, -CAVITATION_FLOOR_PA, -CAVITATION_FLOOR_PA, -math.inf, -math.inf),
)

#: The rig's equations as templates over their sites; rotary_rig.effects composes the effects.
TEMPLATE = Template(
    base=_BASE,
    sites=(Site("spool_lag", _spool_lag), Site("vane_leakage", _vane_leakage)),
    functions={"derivative": rotary_derivative, "outputs": rotary_outputs},
)

#: The bare rig: the sites at their identities.
ROTARY = compose(TEMPLATE).model
