"""Plant ``mts_press``: an MTS servo-hydraulic press under closed-loop displacement control pushing
a load (an MR damper), as recorded in ``data/mts_mr_damper/``.

The press's own controller closes the displacement loop, so from the commanded to the measured
displacement the actuator behaves as a low-order linear system; the load is a viscous damper with a
spring and a preload, its force read by the load cell. The effects of the gap library act on it:
the load's yield (Bouc-Wen) friction, the actuator's own seal friction, the servo-valve lag.

States x (units)::

    0 position_m      actuator displacement x, m
    1 velocity_m_s    x'
    (load_z           the Bouc-Wen state of the load's yield friction, -1..1, added by the effect
                      ``load_friction``)

Input u: ``position_cmd_mm`` (the commanded displacement r).

Equations::

    loop:  tau x'' + x' = K (g r - x) - (F_extra) / b_h
           K loop gain (1/s), tau valve and actuator lag (s), g command scale;  F_extra the force
           beyond the linear load the loop was calibrated with, which slows the actuator through
           the valve's flow-pressure characteristic: b_h (N s/m) is the loop's velocity stiffness
    load:  F = c x' + k x + f0 + F_load                    (load cell, N)
           F_extra = F_load + F_s

Sites (``hil_plant.models.compose``), where the effects of ``hil_plant.rigs.mts_press.effects``
attach; at their identities (the bare rig) F_load = F_s = 0 and tau is the config's:

    load_reaction   F_load: the load's force beyond the linear one   (``load_friction``: F_y z,
                    z' = (x' / x_y)(1 - |z|^n (beta sign(x' z) + 1 - beta)), Bouc-Wen)
    friction_excess F_s: the actuator's own seal friction            (``friction_stiction``:
                    F_c tanh(x'/v_reg) + F_b exp(-(x'/v_str)^2) tanh(x'/v_reg)); it acts on the
                    piston before the load cell, so it slows the displacement but is not in the
                    measured force
    spool_lag       tau                                              (``valve_dynamics``: r_tau tau)
    effect_states   the effects' own states (load_z)

Outputs: ``position_mm`` (x + x_off: the recorded displacement's zero sits x_off from the
command's), ``force_N`` (F).

Where the numbers come from: K, tau, g, x_off, c, k and f0 are calibrated on the 0 A run (the damper
nearly passive), ``configs/mts_press_mr_damper.yaml``; the data's transfer from command to
displacement is a first-order lag of about 7.4 Hz with some 4 ms of further lag, which the second-
order loop reproduces. b_h is not identifiable from the 0 A run (the linear load is absorbed in K
and tau); the diagnosis fits it with the load friction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from hil_plant.models.base import FloatArray, ModelParams, PlantModel
from hil_plant.models.compose import Site, Template, compose

M_PER_MM = 1.0e-3


@dataclass(frozen=True)
class PressParams(ModelParams):
    """Parameters of the press and its load, SI units in the names."""

    loop_gain_1_s: float = 46.5
    loop_lag_s: float = 4.4e-3
    command_gain: float = 1.0
    position_offset_mm: float = 0.0
    damping_Ns_m: float = 5.0e3
    stiffness_N_m: float = 0.0
    preload_N: float = -250.0
    velocity_stiffness_Ns_m: float = 1.0e6

    BOUNDS: ClassVar[dict[str, tuple[float, float]]] = {
        "loop_gain_1_s": (0.1, 1e4),
        "loop_lag_s": (1e-5, 1.0),
        "command_gain": (0.1, 10.0),
        "position_offset_mm": (-1e3, 1e3),
        "damping_Ns_m": (0.0, 1e8),
        "stiffness_N_m": (-1e8, 1e8),
        "preload_N": (-1e6, 1e6),
        "velocity_stiffness_Ns_m": (1.0, 1e12),
    }


_I = PressParams.index
_K, _TAU, _G, _OFF = _I("loop_gain_1_s"), _I("loop_lag_s"), _I("command_gain"), _I("position_offset_mm")
_C, _KS, _F0, _BH = _I("damping_Ns_m"), _I("stiffness_N_m"), _I("preload_N"), _I("velocity_stiffness_Ns_m")


def _load_reaction(x: FloatArray, p: FloatArray) -> float:
    """site load_reaction: the load's force beyond its linear law, N (in the measured force)."""
    return 0.0


def _friction_excess(velocity_m_s: float, x: FloatArray, p: FloatArray) -> float:
    """site friction_excess: the actuator's own friction, N (before the load cell)."""
    return 0.0


def _spool_lag(tau_s: float, p: FloatArray) -> float:
    """site spool_lag: the valve and actuator lag, s."""
    return tau_s


def _effect_states(x: FloatArray, u: FloatArray, p: FloatArray, dxdt: FloatArray) -> None:
    """site effect_states: the derivatives of the states effects add (none on the bare rig)."""


# the templates call the sites by these names; compose() binds each to an effect's form or to the
# identity above
site_load_reaction = _load_reaction
site_friction_excess = _friction_excess
site_spool_lag = _spool_lag
site_effect_states = _effect_states


def press_derivative(x: FloatArray, u: FloatArray, p: FloatArray, dxdt: FloatArray) -> None:
    """dx/dt of the press (module docstring)."""
    position, velocity = x[0], x[1]
    command = p[_G] * u[0] * M_PER_MM
    extra = site_load_reaction(x, p) + site_friction_excess(velocity, x, p)
    tau = site_spool_lag(p[_TAU], p)
    dxdt[0] = velocity
    dxdt[1] = (p[_K] * (command - position) - velocity - extra / p[_BH]) / tau
    site_effect_states(x, u, p, dxdt)


def press_outputs(x: FloatArray, u: FloatArray, p: FloatArray, y: FloatArray) -> None:
    """Readings: displacement in mm and the load cell force in N."""
    y[0] = x[0] / M_PER_MM + p[_OFF]
    y[1] = p[_C] * x[1] + p[_KS] * x[0] + p[_F0] + site_load_reaction(x, p)


SITES = (
    Site("load_reaction", _load_reaction),
    Site("friction_excess", _friction_excess),
    Site("spool_lag", _spool_lag),
    Site("effect_states", _effect_states, states={"SPEED_STATE": "velocity_m_s"}, chain=True),
)


def _initial_guess(params: ModelParams, u: FloatArray) -> FloatArray:
    assert isinstance(params, PressParams)
    return np.array([params.command_gain * float(u[0]) * M_PER_MM, 0.0], dtype=np.float64)


_BASE = PlantModel(
    name="mts_press",
    paper="MTS press pushing an MR damper (data/mts_mr_damper, DanielMaurelE/vRTHS_AMBC_MRdamper)",
    params_type=PressParams,
    state_names=("position_m", "velocity_m_s"),
    state_scales=(1.0e-3, 1.0e-2),
    input_names=("position_cmd_mm",),
    input_defaults=(0.0,),
    input_limits=((-1.0e4, 1.0e4),),
    output_names=("position_mm", "force_N"),
    derivative=None,
    outputs=None,
    initial_guess=_initial_guess,
    steady_free=(True, True),
    jacobian_rows=((1,), (0, 1)),
    state_lower_bounds=(-math.inf, -math.inf),
)

#: The press's equations as templates over their sites: the bare rig and every model with effects
#: attached (hil_plant.rigs.mts_press.effects) are composed from it.
TEMPLATE = Template(
    base=_BASE,
    sites=SITES,
    functions={"derivative": press_derivative, "outputs": press_outputs},
)

#: The bare press: every site at its identity.
MTS_PRESS = compose(TEMPLATE).model
