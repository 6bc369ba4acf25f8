"""The plants the gap diagnosis knows: the augmented model, nominal drift parameters, effects, regimes.

For every plant the diagnosis needs (a table, like python-can's backends, imported lazily):

- the augmented model that carries the effects as parameters (``hil_plant.models.hst_gap_plant``,
  ``hil_plant.rigs.mts_press.equations``), and how to build its parameters from the plant config's;
- the nominal parameters that drift in service and are re-fitted before any effect is blamed
  (valve flow gain, friction levels): a gap those explain is not a missing effect;
- the effects it carries (``hil_plant.gap.effects``), each with its parameters' null values, probe
  magnitudes for the screen and bounds;
- how to tag operating regimes from the measured signals (which signal is the speed, which inputs
  are commands whose steps start transients, where the plant saturates).

Numbers here are physical scales of the plant class, not tuned to any test case: probes are "clearly
visible" magnitudes (a dead band of 0.3 / 1 / 2.5 mA for a 15 mA valve), tolerances are what an
ordinary datasheet spread gives (leakage within +-25 %, stiffness within +-15 %).
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable
from dataclasses import dataclass

from hil_plant.gap.effects import FitParam, PlantEffect
from hil_plant.models.base import FloatArray, ModelParams, PlantModel
from hil_plant.rigs import get_rig
from hil_plant.rigs.spec import DiagnosisSpec, NominalParam, RegimeSpec, Rig

__all__ = ["GapPlant", "NominalParam", "RegimeSpec", "gap_plant"]


@dataclass(frozen=True)
class GapPlant:
    """What the diagnosis needs of one plant (module docstring)."""

    name: str
    model: PlantModel
    make_params: Callable[[ModelParams], ModelParams]
    required_inputs: tuple[str, ...]
    nominal: tuple[NominalParam, ...]
    effects: dict[str, PlantEffect]
    regimes: RegimeSpec
    prepare_state: Callable[[FloatArray, FloatArray], None]
    substeps: int = 1  # sub-steps of the fits (the config's count is for real time, not needed here)
    warmup_s: float = 0.4  # a fit window starts this long before its first compared sample
    # seconds of fit windows (the cost of a fit scales with it). Every fit moves all the drift
    # parameters (seven for the hst plant) with the effect's: on 4 s of windows the hst re-fit traded
    # them against a weak missing effect (a loading valve's low-pressure law taken up by the pump's
    # displacement, +5 %, and the viscous friction, -29 %, which then missed on held-out data by
    # 2.5 times the true parameters' gap); 8 s kept them within 2 % of the truth
    fit_budget_s: float = 8.0
    screen_budget_s: float = 3.0
    # readings never compared: an integral of speed (angle) drifts with any speed error
    not_compared: tuple[str, ...] = ()
    # effects of the library this plant cannot carry, with the reason (the report lists them)
    not_applicable: dict[str, str] = dataclasses.field(default_factory=dict)
    # (switch, reading): a 0/1 parameter turned on whenever every run logs that reading (the
    # piston ripple phased by the logged shaft angle rather than by the model's drifting one)
    reading_switches: tuple[tuple[str, str], ...] = ()

    def nominal_params(self, params: ModelParams) -> tuple[FitParam, ...]:
        """The nominal drift parameters as fit parameters around the config's values."""
        found = []
        for item in self.nominal:
            value = float(getattr(params, item.name))
            if item.abs_low is not None and item.abs_high is not None:
                found.append(
                    FitParam(item.name, item.unit, value, item.abs_low, item.abs_high, magnitude=False)
                )
                continue
            low, high = sorted((value * item.rel_low, value * item.rel_high))
            found.append(FitParam(item.name, item.unit, value, low, high, log=value > 0.0, magnitude=False))
        return tuple(found)


def _augment(params_type: type[ModelParams]) -> Callable[[ModelParams], ModelParams]:
    def make(params: ModelParams) -> ModelParams:
        if isinstance(params, params_type):
            return params
        return params_type(**dataclasses.asdict(params))

    return make


def _with_phase_columns(model: PlantModel, columns: dict[str, tuple[int, ...]]) -> PlantModel:
    """The model with the Jacobian columns of its phase states declared (see ``_hst``)."""
    rows = list(model.jacobian_rows)
    for state, depends in columns.items():
        j = model.state_names.index(state)
        rows[j] = tuple(sorted(set(rows[j]) | set(depends)))
    return dataclasses.replace(model, jacobian_rows=tuple(rows))


def hst_library(rig: Rig, spec: DiagnosisSpec) -> GapPlant:
    from hil_plant.models.hst_gap_plant import HST_GAP, HstGapParams, prepare_state

    # The fits simulate the plant with the ripples on, where its phase states are not a non-stiff
    # forcing: the drive current ripple reaches the spool through wn^2 (4e5 1/s^2 at 100 Hz) and
    # the piston ripple the port pressures through the oil stiffness. With their Jacobian columns
    # left out (the model's choice for real time, where the ripples are off) the W-method's error
    # estimate fails on nearly every frame at one sub-step and a 0.5 mA, 50 Hz ripple diverges,
    # so a fit sees a cliff where the effect should grow. With them in, the ripple runs at the
    # nominal cost (refined frames as without it). angle -> ports, shaft (the ripple's phase);
    # time -> spool rate (current ripple), ports and shaft (ripple phased by the logged angle).
    model = _with_phase_columns(HST_GAP, {"angle_rad": (2, 3, 4), "time_s": (1, 2, 3, 4)})

    effects = {
        "valve_dead_band": PlantEffect(
            "valve_dead_band",
            (FitParam("gap_dead_band_mA", "mA", 0.0, 0.0, 10.0, probes=(0.3, 1.0, 2.5), tolerance=0.05),),
        ),
        "friction_stiction": PlantEffect(
            "friction_stiction",
            (
                FitParam("gap_stiction_excess_Nm", "N m", 0.0, 0.0, 30.0, probes=(1.0, 4.0), tolerance=0.2),
                FitParam(
                    "gap_stribeck_speed_rad_s",
                    "rad/s",
                    1.0,
                    0.05,
                    30.0,
                    probes=(0.7, 1.5, 3.0),
                    start=3.0,
                    log=True,
                    magnitude=False,
                ),
            ),
        ),
        "load_valve_nonlinear": PlantEffect(
            "load_valve_nonlinear",
            (
                FitParam("gap_load_crack_Pa", "Pa", 0.0, 0.0, 5.0e6, probes=(2e5, 8e5), tolerance=2.0e4),
                FitParam("gap_load_full_open_Pa", "Pa", 0.0, 0.0, 5.0e6, probes=(3e5, 10e5), tolerance=2.0e4),
                FitParam(
                    "gap_load_stop_sharpness", "1", 3.0, 1.0, 10.0, start=3.0, log=True, magnitude=False
                ),
            ),
            alternatives=True,
        ),
        "piston_ripple": PlantEffect(
            "piston_ripple",
            (
                FitParam("gap_ripple_cos", "1", 0.0, -0.2, 0.2, probes=(0.01,), tolerance=0.002),
                FitParam("gap_ripple_sin", "1", 0.0, -0.2, 0.2, probes=(0.01,), tolerance=0.002),
            ),
            screen="linear",
        ),
        "bulk_modulus": PlantEffect(
            "bulk_modulus",
            (
                FitParam("gap_air_fraction", "1", 0.0, 0.0, 0.05, probes=(3e-4, 3e-3), tolerance=2e-5),
                FitParam("gap_stiffness_ratio", "1", 1.0, 0.02, 3.0, probes=(0.3,), log=True, tolerance=0.15),
            ),
        ),
        "line_dynamics": PlantEffect(
            "line_dynamics",
            (
                FitParam(
                    "gap_line_inertance_kg_m4",
                    "kg/m^4",
                    0.0,
                    1.0e6,
                    1.0e10,
                    probes=(3e7, 3e8),
                    log=True,
                    tolerance=2.0e6,
                ),
            ),
        ),
        "valve_dynamics": PlantEffect(
            "valve_dynamics",
            (
                FitParam(
                    "gap_spool_wn_ratio", "1", 1.0, 0.05, 5.0, probes=(0.4, 2.5), log=True, tolerance=0.15
                ),
                FitParam(
                    "gap_spool_zeta_ratio", "1", 1.0, 0.1, 10.0, probes=(0.3, 2.5), log=True, tolerance=0.15
                ),
            ),
        ),
        "supply_pressure_droop": PlantEffect(
            "supply_pressure_droop",
            (
                FitParam(
                    "gap_supply_droop_Pa_s_m3", "Pa s/m^3", 0.0, 0.0, 5e11, probes=(1e10, 4e10), tolerance=1e9
                ),
            ),
        ),
        "leakage_change": PlantEffect(
            "leakage_change",
            (
                FitParam(
                    "gap_cross_leak_factor", "1", 1.0, 0.05, 100.0, probes=(4.0,), log=True, tolerance=0.3
                ),
                FitParam(
                    "gap_external_leak_factor", "1", 1.0, 0.05, 100.0, probes=(4.0,), log=True, tolerance=0.3
                ),
            ),
        ),
        "drive_current_noise": PlantEffect(
            "drive_current_noise",
            (
                FitParam("gap_current_sin_mA", "mA", 0.0, -5.0, 5.0, probes=(0.2,), tolerance=0.02),
                FitParam("gap_current_cos_mA", "mA", 0.0, -5.0, 5.0, probes=(0.2,), tolerance=0.02),
                FitParam("gap_current_freq_Hz", "Hz", 0.0, 0.5, 450.0, start=50.0, magnitude=False),
            ),
            screen="linear",
        ),
        "load_friction": PlantEffect(
            "load_friction",
            (
                FitParam("gap_load_yield_Nm", "N m", 0.0, 0.0, 30.0, probes=(0.7, 2.5), tolerance=0.1),
                FitParam(
                    "gap_load_yield_angle_rad", "rad", 0.05, 1e-3, 3.0, start=0.05, log=True, magnitude=False
                ),
            ),
        ),
    }
    return GapPlant(
        name=rig.name,
        model=model,
        make_params=_augment(HstGapParams),
        required_inputs=spec.required_inputs,
        nominal=spec.nominal,
        effects=effects,
        regimes=spec.regimes,
        prepare_state=prepare_state,
        not_compared=("angle_rad",),
        # the ripple is locked to the real shaft: the model's angle drifts from it by the integral
        # of any speed error (1 % of 25 rad/s is 4 rad over a 16 s run, many periods of an
        # 18-per-revolution line), so a phase fitted on one run would not hold on another
        reading_switches=(("gap_ripple_angle_ref", "angle_rad"),),
    )


def press_library(rig: Rig, spec: DiagnosisSpec) -> GapPlant:
    from hil_plant.rigs.mts_press.equations import PressParams, prepare_state

    coupling = FitParam(
        "velocity_stiffness_Ns_m", "N s/m", 1.0e6, 1.0e3, 1.0e10, start=1.0e7, log=True, magnitude=False
    )
    effects = {
        "load_friction": PlantEffect(
            "load_friction",
            (
                FitParam("gap_load_yield_N", "N", 0.0, 0.0, 1.0e5, probes=(300.0, 1000.0), tolerance=20.0),
                FitParam(
                    "gap_load_yield_travel_m", "m", 2e-4, 1e-6, 5e-3, start=2e-4, log=True, magnitude=False
                ),
                # the Bouc-Wen shape: n sets how sharply the force yields, beta how stiffly it unloads
                FitParam("gap_load_shape_n", "1", 2.0, 0.5, 5.0, start=2.0, log=True, magnitude=False),
                FitParam("gap_load_beta", "1", 0.5, 0.01, 1.0, start=0.5, magnitude=False),
                coupling,
            ),
        ),
        "friction_stiction": PlantEffect(
            "friction_stiction",
            (
                FitParam("gap_seal_coulomb_N", "N", 0.0, 0.0, 1.0e5, probes=(300.0, 1000.0), tolerance=20.0),
                FitParam("gap_seal_breakaway_excess_N", "N", 0.0, 0.0, 1.0e5, start=100.0, magnitude=False),
                FitParam(
                    "gap_seal_stribeck_m_s", "m/s", 5e-3, 1e-5, 0.5, start=5e-3, log=True, magnitude=False
                ),
                coupling,
            ),
        ),
        "valve_dynamics": PlantEffect(
            "valve_dynamics",
            (FitParam("gap_lag_ratio", "1", 1.0, 0.05, 20.0, probes=(0.5, 2.0), log=True, tolerance=0.1),),
        ),
    }
    return GapPlant(
        name=rig.name,
        model=rig.model,
        make_params=_augment(PressParams),
        required_inputs=spec.required_inputs,
        nominal=spec.nominal,
        effects=effects,
        regimes=spec.regimes,
        prepare_state=prepare_state,
        warmup_s=0.3,
        fit_budget_s=10.0,
        screen_budget_s=6.0,
        not_applicable={
            "valve_dead_band": "the press's controller and valve are not modelled apart",
            "load_valve_nonlinear": "the press has no loading valve",
            "piston_ripple": "no hydrostatic unit",
            "bulk_modulus": "the closed loop hides the oil column; its stiffness is in the loop lag",
            "line_dynamics": "the closed loop hides the lines; their lag is in the loop lag",
            "supply_pressure_droop": "no supply model in the closed-loop actuator",
            "leakage_change": "no leakage path in the closed-loop actuator",
            "drive_current_noise": "the valve drive is inside the MTS controller",
        },
    )


def cylinder_library(rig: Rig, spec: DiagnosisSpec) -> GapPlant:
    from hil_plant.models.cylinder_gap_plant import CYLINDER_GAP, CylinderGapParams, prepare_state

    # the command ripple's phase drives the spool (as for the hst plant, see ``_hst``)
    model = _with_phase_columns(CYLINDER_GAP, {"time_s": (0,)})

    effects = {
        "valve_dead_band": PlantEffect(
            "valve_dead_band",
            (FitParam("gap_dead_band_frac", "1", 0.0, 0.0, 0.3, probes=(0.02, 0.06, 0.15), tolerance=0.003),),
        ),
        "friction_stiction": PlantEffect(
            "friction_stiction",
            (
                FitParam("gap_stiction_excess_N", "N", 0.0, 0.0, 2000.0, probes=(20.0, 80.0), tolerance=2.0),
                FitParam(
                    "gap_stribeck_speed_m_s", "m/s", 0.01, 1e-4, 0.5, start=0.01, log=True, magnitude=False
                ),
            ),
        ),
        "bulk_modulus": PlantEffect(
            "bulk_modulus",
            (
                FitParam("gap_air_fraction", "1", 0.0, 0.0, 0.05, probes=(3e-4, 3e-3), tolerance=2e-5),
                FitParam("gap_stiffness_ratio", "1", 1.0, 0.02, 3.0, probes=(0.3,), log=True, tolerance=0.15),
            ),
        ),
        "valve_dynamics": PlantEffect(
            "valve_dynamics",
            (FitParam("gap_tau_ratio", "1", 1.0, 0.05, 20.0, probes=(0.4, 3.0), log=True, tolerance=0.15),),
        ),
        "supply_pressure_droop": PlantEffect(
            "supply_pressure_droop",
            (FitParam("gap_pump_flow_ratio", "1", 1.0, 0.05, 2.0, probes=(0.6,), log=True, tolerance=0.05),),
        ),
        "leakage_change": PlantEffect(
            "leakage_change",
            (
                FitParam(
                    "gap_cross_leak_m3_s_Pa",
                    "m^3/(s Pa)",
                    0.0,
                    0.0,
                    1e-9,
                    probes=(2e-12, 2e-11),
                    tolerance=1e-13,
                ),
                FitParam("gap_null_leak_factor", "1", 1.0, 0.0, 1000.0, probes=(10.0,), tolerance=0.5),
            ),
        ),
        "drive_current_noise": PlantEffect(
            "drive_current_noise",
            (
                FitParam("gap_cmd_sin_pct", "%", 0.0, -50.0, 50.0, probes=(1.0,), tolerance=0.1),
                FitParam("gap_cmd_cos_pct", "%", 0.0, -50.0, 50.0, probes=(1.0,), tolerance=0.1),
                FitParam("gap_cmd_freq_Hz", "Hz", 0.0, 0.5, 450.0, start=50.0, magnitude=False),
            ),
            screen="linear",
        ),
        "load_friction": PlantEffect(
            "load_friction",
            (
                FitParam("gap_load_yield_N", "N", 0.0, 0.0, 5000.0, probes=(20.0, 80.0), tolerance=2.0),
                FitParam(
                    "gap_load_yield_travel_m", "m", 2e-4, 1e-6, 1e-2, start=2e-4, log=True, magnitude=False
                ),
            ),
        ),
    }
    return GapPlant(
        name=rig.name,
        model=model,
        make_params=_augment(CylinderGapParams),
        required_inputs=spec.required_inputs,
        nominal=spec.nominal,
        effects=effects,
        regimes=spec.regimes,
        prepare_state=prepare_state,
        not_applicable={
            "line_dynamics": "the rig's lines are lumped into the chamber volumes V01, V02 (as in the paper)",
            "piston_ripple": "the pump is a constant-flow source, the actuator a cylinder",
            "load_valve_nonlinear": "the cylinder rig has no loading valve",
        },
    )


_cache: dict[str, GapPlant] = {}


def gap_plant(name: str) -> GapPlant:
    """The gap description of rig ``name`` (its ``Rig.diagnosis``); KeyError when the rig has none."""
    if name in _cache:
        return _cache[name]
    rig = get_rig(name)
    spec = rig.diagnosis
    if spec is None:
        raise KeyError(f"rig {name!r} declares no gap diagnosis (Rig.diagnosis)")
    module_name, _, attribute = spec.library.partition(":")
    library: Callable[[Rig, DiagnosisSpec], GapPlant] = getattr(
        importlib.import_module(module_name), attribute
    )
    _cache[name] = library(rig, spec)
    return _cache[name]
