"""Plant ``mts_press``: an MTS servo-hydraulic press under closed-loop displacement control pushing
a load (an MR damper), as recorded in ``data/mts_mr_damper/``.

The press's own controller closes the displacement loop, so from the commanded to the measured
displacement the actuator behaves as a low-order linear system; the load is a viscous damper with a
spring and a preload, its force read by the load cell. The effects of the gap library act on it:
the load's yield (Bouc-Wen) friction, the actuator's own seal friction, the servo-valve lag.

States x (units)::

    0 position_m      actuator displacement x, m
    1 velocity_m_s    x'
    2 load_z          Bouc-Wen state of the load's yield friction, -1..1

Input u: ``position_cmd_mm`` (the commanded displacement r).

Equations::

    loop:  tau x'' + x' = K (g r - x) - (F_extra) / b_h
           K loop gain (1/s), tau valve and actuator lag (s), g command scale;  F_extra the force
           beyond the linear load the loop was calibrated with, which slows the actuator through
           the valve's flow-pressure characteristic: b_h (N s/m) is the loop's velocity stiffness
    load:  F = c x' + k x + f0 + F_y z                     (load cell, N)
           z' = (x' / x_y)(1 - |z|^n (beta sign(x' z) + 1 - beta))       (``load_friction``)
    seal:  F_s = F_c tanh(x'/v_reg) + (F_b - F_c) exp(-(x'/v_str)^2) tanh(x'/v_reg)
           the actuator's own friction (``friction_stiction``): it acts on the piston before the
           load cell, so it slows the displacement but is not in the measured force
           F_extra = F_y z + F_s
    lag:   tau_eff = r_tau tau                                               (``valve_dynamics``)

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
from numba import njit

from hil_plant.models.base import FloatArray, ModelParams, PlantModel
from hil_plant.models.effects import bouc_wen_rate, stribeck_excess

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
    gap_load_yield_N: float = 0.0
    gap_load_yield_travel_m: float = 2.0e-4
    gap_load_shape_n: float = 2.0
    gap_load_beta: float = 0.5
    gap_seal_coulomb_N: float = 0.0
    gap_seal_breakaway_excess_N: float = 0.0
    gap_seal_stribeck_m_s: float = 5.0e-3
    gap_seal_v_reg_m_s: float = 1.0e-3
    gap_lag_ratio: float = 1.0

    BOUNDS: ClassVar[dict[str, tuple[float, float]]] = {
        "loop_gain_1_s": (0.1, 1e4),
        "loop_lag_s": (1e-5, 1.0),
        "command_gain": (0.1, 10.0),
        "position_offset_mm": (-1e3, 1e3),
        "damping_Ns_m": (0.0, 1e8),
        "stiffness_N_m": (-1e8, 1e8),
        "preload_N": (-1e6, 1e6),
        "velocity_stiffness_Ns_m": (1.0, 1e12),
        "gap_load_yield_N": (0.0, 1e6),
        "gap_load_yield_travel_m": (1e-7, 1.0),
        "gap_load_shape_n": (0.5, 5.0),
        "gap_load_beta": (0.0, 1.0),
        "gap_seal_coulomb_N": (0.0, 1e6),
        "gap_seal_breakaway_excess_N": (0.0, 1e6),
        "gap_seal_stribeck_m_s": (1e-6, 10.0),
        "gap_seal_v_reg_m_s": (1e-7, 1.0),
        "gap_lag_ratio": (0.01, 100.0),
    }


_I = PressParams.index
_K, _TAU, _G, _OFF = _I("loop_gain_1_s"), _I("loop_lag_s"), _I("command_gain"), _I("position_offset_mm")
_C, _KS, _F0, _BH = _I("damping_Ns_m"), _I("stiffness_N_m"), _I("preload_N"), _I("velocity_stiffness_Ns_m")
_FY, _XY, _N, _BETA = (
    _I("gap_load_yield_N"),
    _I("gap_load_yield_travel_m"),
    _I("gap_load_shape_n"),
    _I("gap_load_beta"),
)
_FC, _FB, _VSTR, _VREG = (
    _I("gap_seal_coulomb_N"),
    _I("gap_seal_breakaway_excess_N"),
    _I("gap_seal_stribeck_m_s"),
    _I("gap_seal_v_reg_m_s"),
)
_LAGR = _I("gap_lag_ratio")


@njit(cache=True)
def press_derivative(x: FloatArray, u: FloatArray, p: FloatArray, dxdt: FloatArray) -> None:
    """dx/dt of the press (module docstring)."""
    position, velocity, z = x[0], x[1], x[2]
    command = p[_G] * u[0] * M_PER_MM
    seal = p[_FC] * math.tanh(velocity / p[_VREG]) + stribeck_excess(velocity, p[_FB], p[_VSTR], p[_VREG])
    extra = p[_FY] * z + seal
    tau = p[_TAU] * p[_LAGR]
    dxdt[0] = velocity
    dxdt[1] = (p[_K] * (command - position) - velocity - extra / p[_BH]) / tau
    dxdt[2] = bouc_wen_rate(z, velocity, p[_XY], p[_N], p[_BETA]) if p[_FY] > 0.0 else 0.0


@njit(cache=True)
def press_outputs(x: FloatArray, u: FloatArray, p: FloatArray, y: FloatArray) -> None:
    """Readings: displacement in mm and the load cell force in N."""
    y[0] = x[0] / M_PER_MM + p[_OFF]
    y[1] = p[_C] * x[1] + p[_KS] * x[0] + p[_F0] + p[_FY] * x[2]


def _initial_guess(params: ModelParams, u: FloatArray) -> FloatArray:
    assert isinstance(params, PressParams)
    return np.array([params.command_gain * float(u[0]) * M_PER_MM, 0.0, 0.0], dtype=np.float64)


def prepare_state(x: FloatArray, p: FloatArray) -> None:
    """Window start: the load's hysteresis state follows the direction of motion."""
    x[2] = float(np.tanh(x[1] / 1.0e-3)) if p[_FY] > 0.0 else 0.0


MTS_PRESS = PlantModel(
    name="mts_press",
    paper="MTS press pushing an MR damper (data/mts_mr_damper, DanielMaurelE/vRTHS_AMBC_MRdamper)",
    params_type=PressParams,
    state_names=("position_m", "velocity_m_s", "load_z"),
    state_scales=(1.0e-3, 1.0e-2, 1.0),
    input_names=("position_cmd_mm",),
    input_defaults=(0.0,),
    input_limits=((-1.0e4, 1.0e4),),
    output_names=("position_mm", "force_N"),
    derivative=press_derivative,
    outputs=press_outputs,
    initial_guess=_initial_guess,
    steady_free=(True, True, True),
    jacobian_rows=((1,), (0, 1, 2), (1, 2)),
    state_lower_bounds=(-math.inf, -math.inf, -1.0),
)
