"""The blind benchmark of the gap diagnosis: cases from the truth simulator, diagnosed from their logs
alone, scored against what was hidden.

A case is a rig (``hil_plant.bench.gap_truth``) whose nominal parameters are perturbed by up to +-3 %
(flow gain, displacements, friction, inertia, stiffnesses, leakages, supply, spool), with 0, 1 or 2
hidden effects at a level from 0.25 (barely detectable) to 1 (strong) of each effect's strong
magnitude (``STRONG``), recorded twice through noisy, quantised transducers: a fit run (current
steps between random levels, load-resistance steps) and a held-out run with another excitation (a
current sweep, a ramp through zero, other load steps). The diagnosis sees the two logs and the hst
config, nothing else.

Scores:

- top-1: the first-ranked qualifying entry is the hidden effect (single-effect cases; strict: that
  effect alone; lenient: the entry contains it);
- top-3: the hidden effect is among the first three entries;
- false alarms: cases with no hidden effect whose verdict is ``explained``;
- pairs: two-effect cases whose first entry is exactly the hidden pair;
- parameter error: |fitted - true| / true of the parameter the library and the truth share
  (``RECOVERY``), where their formulations have one;
- gap closure against the oracle: (gap_nominal - gap_diagnosis) / (gap_nominal - gap_oracle) on the
  held-out run, the oracle being the truth's own effect with its true parameters on the true rig,
  noise-free (what a perfect model of the hidden effect would close).

Detectability: a case's effect size is the held-out NRMSE (max over signals) between the rig with
and without its hidden effects, noise-free; cases at or above ``DETECTABLE`` count as above the
threshold.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hil_plant.bench.gap_cases_cylinder import HELD_OUT_RUN_S as CYLINDER_HELD_OUT_RUN_S
from hil_plant.bench.gap_cases_cylinder import cylinder_case_runs, cylinder_recovery
from hil_plant.bench.gap_truth import (
    STARTS,
    TABLE_STEP_S,
    SensorModel,
    TruthParams,
    law_generator,
    log_signals,
    readings_of,
    simulate_truth,
)
from hil_plant.gap.data import MeasuredRun
from hil_plant.gap.diagnosis import diagnose
from hil_plant.gap.metrics import combined_gap, excess, nrmse, signal_range
from hil_plant.gap.options import Options
from hil_plant.gap.plants import gap_plant
from hil_plant.gap.result import Diagnosis
from hil_plant.models.base import FloatArray, ModelParams
from hil_plant.rigs.cylinder.equations import CylinderParams
from hil_plant.rigs.hst.equations import HstParams

DETECTABLE = 0.01
LOGGED = ("p_motor_in_bar", "p_motor_out_bar", "p_pump_bar", "speed_rad_s", "angle_rad", "flow_in_lpm")
PERTURBED = ("kf", "Dm", "Rl", "Tst", "J", "Kpm", "Kpp", "Ripl", "Rlkg", "Psup", "wn", "zeta")


def _kinematic_fundamental() -> float:
    """Amplitude of the 18-per-revolution line of the 9-piston kinematic ripple (relative)."""
    from hil_plant.bench.gap_truth import _kinematic_ripple

    theta = np.linspace(0.0, 2.0 * math.pi, 4096, endpoint=False)
    values = np.array([_kinematic_ripple(float(t), 0.0) for t in theta]) - 1.0
    line = np.fft.rfft(values)[18] * 2.0 / theta.size
    return float(abs(line))


@dataclass(frozen=True)
class Hidden:
    effect_id: str
    level: float
    # the physical family or law the truth makes the effect in ("": its form in ``STRONG``; else a
    # key of ``FORMS`` or ``LAWS``, of ``CYLINDER_FORMS`` or ``CYLINDER_LAWS`` on the cylinder): the
    # library must name the effect however the rig shows it
    form: str = ""


@dataclass(frozen=True)
class Case:
    name: str
    hidden: tuple[Hidden, ...]
    seed: int
    start: str = "settled"  # how both recordings start (hil_plant.bench.gap_truth.STARTS)
    # the case family (``FAMILIES``): its truth simulator is the hst's (hil_plant.bench.gap_truth)
    # or, in ``CYLINDER_FAMILIES``, the cylinder's (gap_truth_cylinder, whose cases draw their own
    # start and excitations from the seed)
    family: str = "hst"


Strength = Callable[[float, TruthParams, SensorModel], tuple[TruthParams, SensorModel]]
_r = dataclasses.replace

#: How the truth makes each hidden effect at a level (1: its strong magnitude), in the truth's own
#: form (module docstring): effect id -> (level, rig, sensors) -> (rig, sensors).
STRONG: dict[str, Strength] = {
    "valve_dead_band": lambda level, p, s: (_r(p, overlap_mA=2.0 * level), s),
    "friction_stiction": lambda level, p, s: (_r(p, lugre_excess_Nm=5.0 * level), s),
    "load_valve_nonlinear": lambda level, p, s: (_r(p, knee_Pa=10.0e5 * level), s),
    "piston_ripple": lambda level, p, s: (_r(p, ripple_scale=4.0 * level), s),
    "bulk_modulus": lambda level, p, s: (_r(p, air_fraction=0.02 * level, hose_ratio=1.0 - 0.4 * level), s),
    "line_dynamics": lambda level, p, s: (_r(p, line_inertance=5.0e8 * level), s),
    "valve_dynamics": lambda level, p, s: (
        _r(p, pilot_tau_s=8.0e-3 * level, spool_slew_mA_s=600.0 / level),
        s,
    ),
    "sensor_delay": lambda level, p, s: (
        p,
        _r(
            s,
            delay_samples={"speed_rad_s": round(100 * level), "flow_in_lpm": round(60 * level)},
            lag_s={"p_motor_in_bar": 0.8e-3 * level},
        ),
    ),
    "sensor_bias_gain": lambda level, p, s: (
        p,
        _r(
            s,
            gain={"p_motor_in_bar": 1.0 + 0.05 * level},
            bias={"p_motor_in_bar": 2.0 * level},
            quadratic={"p_motor_in_bar": 0.005},
        ),
    ),
    "supply_pressure_droop": lambda level, p, s: (_r(p, comp_droop_Pa=30.0e5 * level), s),
    "leakage_change": lambda level, p, s: (_r(p, leak_factor=1.0 + 5.0 * level), s),
    "drive_current_noise": lambda level, p, s: (_r(p, mains_mA=0.5 * level, noise_mA=0.05 * level), s),
    "load_friction": lambda level, p, s: (_r(p, load_yield_Nm=3.0 * level), s),
    # outside the library: a jammed spool stops at 4.5 mA of opening (6 mA at level 0)
    "spool_travel_stop": lambda level, p, s: (_r(p, spool_stop_mA=6.0 - 1.5 * level), s),
    # outside the library, and in one regime only: a make-up valve holds the pump line at 4 bar of
    # charge pressure in reverse rotation, where the library's linear loading valve pulls it below
    # atmosphere (a model-form difference, not a missing effect)
    "pump_line_makeup": lambda level, p, s: (_r(p, makeup_Pa=4.0e5 * level), s),
}


#: The same effects in their other physical families (``hil_plant.bench.gap_truth``'s second table),
#: each formed otherwise than the library's form of that family: (effect id, form) -> strength.
FORMS: dict[tuple[str, str], Strength] = {
    # a throttle: laminar below 4 bar at level 0.5, below 1 bar at level 1 (square-root law above)
    ("load_valve_nonlinear", "orifice"): lambda level, p, s: (
        _r(p, orifice_transition_Pa=1.0e5 + 6.0e5 * (1.0 - level)),
        s,
    ),
    # a relief poppet that cracks at 1.5 bar (level 0.5) or 3 bar (level 1)
    ("load_valve_nonlinear", "cracking"): lambda level, p, s: (_r(p, crack_Pa=3.0e5 * level), s),
    # a supply hose losing 12.5 bar (level 0.5) or 25 bar (level 1) at 3e-4 m^3/s
    ("supply_pressure_droop", "line"): lambda level, p, s: (
        _r(p, supply_line_R_Pa_s2_m6=25.0e5 * level / (3.0e-4) ** 2),
        s,
    ),
    # a pump of 1.4e-4 m^3/s (level 0.5) or 1.2e-4 m^3/s (level 1) of flow: the valve draws more at speed
    ("supply_pressure_droop", "pump_limited"): lambda level, p, s: (
        _r(p, pump_limit_m3_s=1.6e-4 - 0.4e-4 * level),
        s,
    ),
    ("bulk_modulus", "isothermal"): lambda level, p, s: (
        _r(p, air_fraction=0.02 * level, hose_ratio=1.0 - 0.4 * level, air_exponent=1.0),
        s,
    ),
    ("friction_stiction", "static"): lambda level, p, s: (_r(p, stribeck_excess_Nm=5.0 * level), s),
}


Law = Callable[[float, np.random.Generator, TruthParams, SensorModel], tuple[TruthParams, SensorModel]]


def _u(rng: np.random.Generator, low: float, high: float) -> float:
    return float(rng.uniform(low, high))


def _sign(rng: np.random.Generator) -> float:
    return 1.0 if rng.uniform() < 0.5 else -1.0


def _inverse(value: float, level: float) -> float:
    """A parameter whose effect vanishes as it grows (a corner power, a corner pressure): value /
    level, and 0 (the truth's "none") at level 0, the limit it tends to."""
    return value / level if level > 0.0 else 0.0


def _asymmetric_lap(
    level: float, rng: np.random.Generator, p: TruthParams, s: SensorModel
) -> tuple[TruthParams, SensorModel]:
    heavy = level * _u(rng, 1.5, 2.5)
    light = heavy * _u(rng, 0.0, 0.4)
    if rng.uniform() < 0.5:
        return _r(p, overlap_mA=heavy, lap_negative_mA=light), s
    return _r(p, overlap_mA=light, lap_negative_mA=heavy), s


def _asymmetric_stiction(
    level: float, rng: np.random.Generator, p: TruthParams, s: SensorModel
) -> tuple[TruthParams, SensorModel]:
    heavy = level * _u(rng, 4.5, 7.0)
    light = heavy * _u(rng, 0.0, 0.4)
    forward, reverse = (heavy, light) if rng.uniform() < 0.5 else (light, heavy)
    speed = _u(rng, 1.0, 3.0)
    return _r(
        p, stribeck_excess_Nm=forward, stribeck_excess_reverse_Nm=reverse, stribeck_speed_rad_s=speed
    ), s


def _hose_wall(
    level: float, rng: np.random.Generator, p: TruthParams, s: SensorModel
) -> tuple[TruthParams, SensorModel]:
    # the hoses' compliance at 50 bar 3..8 times the port volume's own oil's (1 / (Kpm hose_ratio)):
    # a rubber hose's effective bulk modulus is a few hundred MPa, the oil's 1.5 GPa
    stiffening = _u(rng, 30.0e5, 80.0e5)
    at_50_bar = level * _u(rng, 3.0, 8.0) / (p.Kpm * p.hose_ratio)
    return _r(
        p, hose_compliance_m3_Pa=at_50_bar * (1.0 + 50.0e5 / stiffening), hose_stiffening_Pa=stiffening
    ), s


def _filter_bypass(
    level: float, rng: np.random.Generator, p: TruthParams, s: SensorModel
) -> tuple[TruthParams, SensorModel]:
    # the element loses 6..15 bar at 2e-4 m^3/s (level 1); the bypass cracks at half to 0.9 of that
    resistance = level * _u(rng, 6.0e5, 15.0e5) / 2.0e-4
    return _r(p, filter_R_Pa_s_m3=resistance, filter_bypass_Pa=_u(rng, 0.5, 0.9) * resistance * 2.0e-4), s


def _speed_scale(
    level: float, rng: np.random.Generator, p: TruthParams, s: SensorModel
) -> tuple[TruthParams, SensorModel]:
    gain = 1.0 + _sign(rng) * level * _u(rng, 0.03, 0.06)
    bias = _sign(rng) * level * _u(rng, 0.5, 1.5)
    return p, _r(s, gain={"speed_rad_s": gain}, bias={"speed_rad_s": bias})


#: The effects of ``TRUTH_EFFECTS`` in further laws (the ``hst_laws`` family; ``gap_truth``'s third
#: table), each drawing its own parameters within physical ranges from the case's ``law_generator``:
#: (effect id, law) -> (level, draws, rig, sensors) -> (rig, sensors). A level scales the law's size,
#: the draws its shape; at level 0 each is the bare rig.
LAWS: dict[tuple[str, str], Law] = {
    ("valve_dead_band", "asymmetric_lap"): _asymmetric_lap,
    ("valve_dead_band", "soft_lap"): lambda level, rng, p, s: (
        _r(p, soft_lap_mA=level * _u(rng, 2.5, 4.5)),
        s,
    ),
    ("friction_stiction", "stribeck_exponent"): lambda level, rng, p, s: (
        _r(
            p,
            stribeck_excess_Nm=level * _u(rng, 4.0, 6.0),
            stribeck_speed_rad_s=_u(rng, 1.0, 3.0),
            stribeck_exponent=_u(rng, 0.4, 0.75),
        ),
        s,
    ),
    ("friction_stiction", "asymmetric"): _asymmetric_stiction,
    ("load_valve_nonlinear", "power_law"): lambda level, rng, p, s: (
        _r(p, load_exponent=1.0 - level * _u(rng, 0.2, 0.45), load_match_Pa=_u(rng, 5.0e5, 20.0e5)),
        s,
    ),
    ("load_valve_nonlinear", "flow_force"): lambda level, rng, p, s: (
        _r(
            p,
            load_flow_force_Pa=_inverse(_u(rng, 10.0e5, 30.0e5), level),
            load_match_Pa=_u(rng, 5.0e5, 20.0e5),
        ),
        s,
    ),
    ("piston_ripple", "worn_piston"): lambda level, rng, p, s: (
        _r(p, worn_piston=level * _u(rng, 0.3, 0.7), ripple_phase_rad=_u(rng, 0.0, 2.0 * math.pi)),
        s,
    ),
    ("piston_ripple", "pump_unit"): lambda level, rng, p, s: (
        _r(
            p,
            pump_ripple_scale=level * _u(rng, 3.0, 6.0),
            pump_pistons=float(rng.choice([5, 7])),
            ripple_phase_rad=_u(rng, 0.0, 2.0 * math.pi),
        ),
        s,
    ),
    ("bulk_modulus", "inlet_air"): lambda level, rng, p, s: (
        _r(p, air_inlet_fraction=level * _u(rng, 0.03, 0.06), air_exponent=_u(rng, 1.0, 1.4)),
        s,
    ),
    ("bulk_modulus", "hose_wall"): _hose_wall,
    ("line_dynamics", "inlet_line"): lambda level, rng, p, s: (
        _r(p, line_inertance=level * _u(rng, 4.0e8, 8.0e8), line_return_ratio=_u(rng, 0.03, 0.15)),
        s,
    ),
    # a short line's small laminar loss, its turbulent loss 2..5 bar at 2e-4 m^3/s
    ("line_dynamics", "turbulent"): lambda level, rng, p, s: (
        _r(
            p,
            line_inertance=level * _u(rng, 3.0e8, 6.0e8),
            line_resistance=1.0e8,
            line_turbulent_Pa_s2_m6=_u(rng, 2.0e5, 5.0e5) / 2.0e-4**2,
        ),
        s,
    ),
    ("valve_dynamics", "first_order"): lambda level, rng, p, s: (
        _r(p, spool_tau_s=level * _u(rng, 6.0e-3, 12.0e-3)),
        s,
    ),
    ("valve_dynamics", "hysteresis"): lambda level, rng, p, s: (
        _r(p, hysteresis_mA=level * _u(rng, 0.8, 1.6), hysteresis_tau_s=_u(rng, 1.0e-3, 3.0e-3)),
        s,
    ),
    ("sensor_delay", "lag"): lambda level, rng, p, s: (
        p,
        _r(
            s,
            lag_s={
                "speed_rad_s": level * _u(rng, 4.0e-3, 10.0e-3),
                "flow_in_lpm": level * _u(rng, 3.0e-3, 8.0e-3),
            },
        ),
    ),
    ("sensor_delay", "pressure_delay"): lambda level, rng, p, s: (
        p,
        _r(
            s,
            delay_samples={
                "p_motor_out_bar": round(level * _u(rng, 40.0, 100.0)),
                "p_pump_bar": round(level * _u(rng, 40.0, 100.0)),
            },
        ),
    ),
    ("sensor_bias_gain", "speed_scale"): _speed_scale,
    ("sensor_bias_gain", "saturating"): lambda level, rng, p, s: (
        p,
        _r(
            s,
            saturation={"p_motor_in_bar": level * _u(rng, 1.0 / 250.0, 1.0 / 120.0)},
            bias={"p_motor_in_bar": level * _u(rng, 0.5, 1.5)},
        ),
    ),
    ("supply_pressure_droop", "power_limited"): lambda level, rng, p, s: (
        _r(p, pump_power_W=_inverse(_u(rng, 900.0, 1200.0), level)),
        s,
    ),
    ("supply_pressure_droop", "filter_bypass"): _filter_bypass,
    ("leakage_change", "turbulent_port_a"): lambda level, rng, p, s: (
        _r(p, port_a_leak_m3_s=level * _u(rng, 3.0, 6.0) * p.leak_match_Pa / p.Rlkg),
        s,
    ),
    ("leakage_change", "case_drain_power"): lambda level, rng, p, s: (
        _r(
            p,
            drain_leak_m3_s=level * _u(rng, 2.0, 5.0) * p.leak_match_Pa / p.Rlkg,
            drain_exponent=_u(rng, 0.55, 0.85),
        ),
        s,
    ),
    ("drive_current_noise", "chopper"): lambda level, rng, p, s: (
        _r(p, chopper_mA=level * _u(rng, 0.4, 0.8), chopper_hz=_u(rng, 60.0, 140.0)),
        s,
    ),
    ("drive_current_noise", "proportional"): lambda level, rng, p, s: (
        _r(p, ripple_fraction=level * _u(rng, 0.06, 0.12), ripple_hz=float(rng.choice([50.0, 60.0]))),
        s,
    ),
    ("load_friction", "maxwell_slip"): lambda level, rng, p, s: (
        _r(p, slip_yield_Nm=level * _u(rng, 2.5, 4.5), slip_angle_rad=_u(rng, 0.03, 0.12)),
        s,
    ),
    # the yield torque 2.5..4.5 N m at 30 bar above the back pressure
    ("load_friction", "pressure_loaded"): lambda level, rng, p, s: (
        _r(p, load_yield_per_Pa=level * _u(rng, 2.5, 4.5) / 30.0e5, load_yield_angle_rad=_u(rng, 0.04, 0.15)),
        s,
    ),
}


# (library parameter, truth value) of the parameter both formulations share
def _recovery(effect_id: str, p: TruthParams) -> tuple[str, float] | None:
    table: dict[str, Callable[[TruthParams], tuple[str, float]]] = {
        "valve_dead_band": lambda q: ("gap_dead_band_mA", q.overlap_mA),
        "friction_stiction": lambda q: ("gap_stiction_excess_Nm", q.lugre_excess_Nm),
        "line_dynamics": lambda q: ("gap_line_inertance_kg_m4", q.line_inertance),
        "supply_pressure_droop": lambda q: ("gap_supply_droop_Pa_s_m3", q.comp_droop_Pa / q.pump_flow_m3_s),
        "leakage_change": lambda q: ("gap_cross_leak_factor", q.leak_factor),
        "drive_current_noise": lambda q: ("|current ripple|", q.mains_mA),
        "load_friction": lambda q: ("gap_load_yield_Nm", q.load_yield_Nm),
        "piston_ripple": lambda q: ("|piston ripple|", q.ripple_scale * _kinematic_fundamental()),
    }
    return table[effect_id](p) if effect_id in table else None


def _recovered(name: str, params: dict[str, float]) -> float | None:
    if name == "|current ripple|":
        return math.hypot(params.get("gap_current_sin_mA", 0.0), params.get("gap_current_cos_mA", 0.0))
    if name == "|piston ripple|":
        return math.hypot(params.get("gap_ripple_cos", 0.0), params.get("gap_ripple_sin", 0.0))
    return params.get(name)


#: The library effects the truth simulator hides, in the order the case seeds follow. The
#: benchmark's own list, not the registry's (``hil_plant.gap.effects.TRUTH_EFFECTS``): an effect a
#: package registers, or one added to the library, must not move the case set or its seeds
#: until the truth simulator is given a form of it.
TRUTH_EFFECTS: tuple[str, ...] = (
    "valve_dead_band",
    "friction_stiction",
    "load_valve_nonlinear",
    "piston_ripple",
    "bulk_modulus",
    "line_dynamics",
    "valve_dynamics",
    "sensor_delay",
    "sensor_bias_gain",
    "supply_pressure_droop",
    "leakage_change",
    "drive_current_noise",
    "load_friction",
)


def default_cases(seed: int = 0) -> list[Case]:
    """Every effect at three levels, ten clean rigs, eight pairs and two rigs with an effect outside
    the library (a jammed spool's travel stop)."""
    cases = [Case(f"none_{k}", (), seed + k) for k in range(10)]
    for i, effect_id in enumerate(TRUTH_EFFECTS):
        for j, level in enumerate((0.25, 0.5, 1.0)):
            cases.append(Case(f"{effect_id}@{level:g}", (Hidden(effect_id, level),), seed + 100 + 10 * i + j))
    rng = np.random.default_rng(seed + 999)
    for k in range(8):
        a, b = rng.choice(len(TRUTH_EFFECTS), size=2, replace=False)
        hidden = (Hidden(TRUTH_EFFECTS[a], 0.7), Hidden(TRUTH_EFFECTS[b], 0.7))
        cases.append(Case(f"{TRUTH_EFFECTS[a]}+{TRUTH_EFFECTS[b]}", hidden, seed + 500 + k))
    for k, level in enumerate((0.5, 1.0)):
        cases.append(
            Case(f"spool_travel_stop@{level:g}", (Hidden("spool_travel_stop", level),), seed + 700 + k)
        )
    return cases


def blind_set() -> list[Case]:
    """The small fixed set the tests score (a few cases, fast); the last one hides an effect that is
    not in the library (a jammed spool's travel stop), which must come out ``unexplained``."""
    return [
        Case("none", (), 11),
        Case("valve_dead_band@1", (Hidden("valve_dead_band", 1.0),), 12),
        Case("sensor_delay@1", (Hidden("sensor_delay", 1.0),), 14),
        # a 50 Hz drive ripple: the fit must carry it at the fits' one sub-step
        Case("drive_current_noise@0.5", (Hidden("drive_current_noise", 0.5),), 13),
        # a pressure transducer's gain and offset, which the nominal re-fit half hides in drift
        Case("sensor_bias_gain@1", (Hidden("sensor_bias_gain", 1.0),), 15),
        Case("spool_travel_stop@1", (Hidden("spool_travel_stop", 1.0),), 21),
    ]


#: The case families of the benchmark, each scored on its own: the hst rig settled at its first
#: inputs (the set above), the hst rig logged from the drive enable or mid-motion, the same with a
#: model-form difference of the truth in one regime and an effect in another, the cylinder rig, the
#: hst rig with effects in their other physical families (``FORMS``), the cylinder rig with its
#: own (``gap_cases_cylinder.CYLINDER_FORMS``), and each rig with every effect in further laws, their
#: parameters drawn per case (``LAWS``, ``gap_cases_cylinder.CYLINDER_LAWS``).
FAMILIES = (
    "hst",
    "hst_starts",
    "hst_model_form",
    "cylinder",
    "hst_forms",
    "cylinder_forms",
    "hst_laws",
    "cylinder_laws",
)
#: The families whose cases come from the cylinder truth (``gap_cases_cylinder``).
CYLINDER_FAMILIES = ("cylinder", "cylinder_forms", "cylinder_laws")
#: The families whose truth is in laws the library was not written in (``LAWS``, ``CYLINDER_LAWS``),
#: reported apart from those that share the library's laws.
LAW_FAMILIES = ("hst_laws", "cylinder_laws")
#: The range a law case's level is drawn from: most draws above the detectability threshold.
LAW_LEVELS = (0.6, 1.0)


def start_cases(seed: int = 0) -> list[Case]:
    """The hst rig logged from rest (the drive enable) and mid-motion: clean rigs, and each effect
    at full strength, the two starts alternating."""
    cases = []
    for k in range(3):
        for start in ("rest", "moving"):
            cases.append(Case(f"none_{start}_{k}", (), seed + 1100 + 2 * k + (start == "moving"), start))
    for i, effect_id in enumerate(TRUTH_EFFECTS):
        start = ("rest", "moving")[i % 2]
        cases.append(Case(f"{effect_id}@1_{start}", (Hidden(effect_id, 1.0),), seed + 1200 + i, start))
    return [dataclasses.replace(c, family="hst_starts") for c in cases]


def model_form_cases(seed: int = 0) -> list[Case]:
    """A model-form difference in one regime (the pump line's make-up valve in reverse rotation:
    outside the library) alone, and with an effect that acts elsewhere."""
    cases = [Case("pump_line_makeup", (Hidden("pump_line_makeup", 1.0),), seed + 1300)]
    for k, effect_id in enumerate(("valve_dead_band", "sensor_delay", "leakage_change", "bulk_modulus")):
        hidden = (Hidden("pump_line_makeup", 1.0), Hidden(effect_id, 1.0))
        cases.append(Case(f"pump_line_makeup+{effect_id}", hidden, seed + 1310 + k))
    return [dataclasses.replace(c, family="hst_model_form") for c in cases]


def form_cases(seed: int = 0) -> list[Case]:
    """The hst rig with each effect of ``FORMS`` in its other physical family, at half and full
    strength: the orifice-law and cracking loading valve, the supply hose and the pump-limited
    supply, isothermal air, and a static friction map."""
    return _form_cases(FORMS, (0.5, 1.0), "", seed + 1400, "hst_forms")


def _form_cases(
    forms: Iterable[tuple[str, str]], levels: Sequence[float], prefix: str, first_seed: int, family: str
) -> list[Case]:
    """Each (effect id, form) at each level, named ``<prefix><effect>~<form>@<level>``."""
    cases = []
    for i, (effect_id, form) in enumerate(forms):
        for j, level in enumerate(levels):
            hidden = (Hidden(effect_id, level, form),)
            name = f"{prefix}{effect_id}~{form}@{level:g}"
            cases.append(Case(name, hidden, first_seed + 10 * i + j, family=family))
    return cases


def cylinder_cases(seed: int = 0) -> list[Case]:
    """The cylinder rig: six clean rigs and each of its effects at half and full strength; each
    case's seed draws its excitations and its start (``hil_plant.bench.gap_cases_cylinder``)."""
    from hil_plant.bench.gap_cases_cylinder import CYLINDER_STRONG

    cases = [Case(f"cyl_none_{k}", (), seed + 2000 + k) for k in range(6)]
    for i, effect_id in enumerate(sorted(CYLINDER_STRONG)):
        for j, level in enumerate((0.5, 1.0)):
            cases.append(
                Case(f"cyl_{effect_id}@{level:g}", (Hidden(effect_id, level),), seed + 2100 + 10 * i + j)
            )
    return [dataclasses.replace(c, family="cylinder") for c in cases]


def cylinder_form_cases(seed: int = 0) -> list[Case]:
    """The cylinder rig with each effect of ``CYLINDER_FORMS`` in its other physical family, at four
    strengths from half to full: the supply hose and the accumulator (they show in the fast moves
    alone, so a case whose held-out run is a sweep falls below the threshold; four draws leave some
    above it)."""
    from hil_plant.bench.gap_cases_cylinder import CYLINDER_FORMS

    return _form_cases(CYLINDER_FORMS, (0.5, 0.7, 0.85, 1.0), "cyl_", seed + 2400, "cylinder_forms")


def _law_cases(
    laws: Iterable[tuple[str, str]],
    clean: int,
    prefix: str,
    first_seed: int,
    family: str,
    starts: Sequence[str],
    seed: int,
) -> list[Case]:
    """``clean`` clean rigs (their starts in turn), then each (effect id, law) once at a level drawn
    in ``LAW_LEVELS`` (two decimals, as the name says it), its start drawn from ``starts``; named
    ``<prefix><effect>~<law>@<level>``. The levels and starts are drawn from the family's seed."""
    rng = np.random.default_rng([seed, 39])
    cases = [
        Case(f"{prefix}laws_none_{k}", (), first_seed + k, starts[k % len(starts)], family)
        for k in range(clean)
    ]
    for i, (effect_id, law) in enumerate(laws):
        level = round(float(rng.uniform(*LAW_LEVELS)), 2)
        start = str(rng.choice(starts))
        hidden = (Hidden(effect_id, level, law),)
        name = f"{prefix}{effect_id}~{law}@{level:g}"
        cases.append(Case(name, hidden, first_seed + 100 + 10 * i, start, family))
    return cases


def law_cases(seed: int = 0) -> list[Case]:
    """The hst rig with each effect in each of its further laws (``LAWS``), parameters drawn per case,
    and six clean rigs; settled, from rest and mid-motion starts."""
    return _law_cases(LAWS, 6, "", seed + 3000, "hst_laws", STARTS, seed)


def cylinder_law_cases(seed: int = 0) -> list[Case]:
    """The cylinder rig with each effect in each of its further laws (``CYLINDER_LAWS``), and four
    clean rigs; each case's seed draws its start and excitations (``gap_cases_cylinder``)."""
    from hil_plant.bench.gap_cases_cylinder import CYLINDER_LAWS, draw

    cases = _law_cases(CYLINDER_LAWS, 4, "cyl_", seed + 4000, "cylinder_laws", ("settled",), seed)
    # the cylinder's seed draws its start: the case says which
    return [dataclasses.replace(c, start=draw(c.seed).start) for c in cases]


def family_cases(family: str, seed: int = 0) -> list[Case]:
    """The cases of one family (``FAMILIES``), or of every family (``all``)."""
    makers = {
        "hst": default_cases,
        "hst_starts": start_cases,
        "hst_model_form": model_form_cases,
        "cylinder": cylinder_cases,
        "hst_forms": form_cases,
        "cylinder_forms": cylinder_form_cases,
        "hst_laws": law_cases,
        "cylinder_laws": cylinder_law_cases,
    }
    if family == "all":
        return [case for name in FAMILIES for case in makers[name](seed)]
    return makers[family](seed)


def _perturbed(seed: int) -> TruthParams:
    rng = np.random.default_rng(seed)
    base = TruthParams()
    changes = {name: getattr(base, name) * (1.0 + rng.uniform(-0.03, 0.03)) for name in PERTURBED}
    changes["Dp"] = changes["Dm"]
    return dataclasses.replace(base, **changes)


def _controller_output(excitation: tuple[FloatArray, FloatArray]) -> tuple[FloatArray, FloatArray]:
    """The commands as a digital controller at 1 kHz outputs them: held for each 1 ms frame (the
    10 kHz tables repeat each frame's value), which is also what its log records."""
    hold = round(1e-3 / TABLE_STEP_S)
    return tuple(np.repeat(x[::hold], hold)[: x.size] for x in excitation)  # type: ignore[return-value]


def _fit_excitation(duration_s: float, seed: int) -> tuple[FloatArray, FloatArray]:
    """Current steps between random levels (0.4..1.2 s each), one slow triangle through zero current,
    and load-resistance steps.

    The triangle (2 -> -1.5 -> 2 mA over 3 s) is what an identification run on a rig does to show
    friction: steps pass through zero speed in a few milliseconds, so stiction and a load's
    hysteresis leave almost nothing in a run of steps alone, and no diagnosis can name an effect its
    fit data does not show (the held-out run's ramp through zero would show it to the scoring only).
    """
    rng = np.random.default_rng(seed + 1)
    n = round(duration_s / TABLE_STEP_S) + 2
    t = np.arange(n) * TABLE_STEP_S
    levels = np.array([-1.5, 0.4, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0])
    current = np.empty(n)
    edge = 0.0
    value = 3.0
    k = 0
    while k < n:
        hold = rng.uniform(0.4, 1.2)
        stop = min(n, round((edge + hold) / TABLE_STEP_S))
        current[k:stop] = value
        value = float(rng.choice(levels))
        edge += hold
        k = stop
    start_s, half_s = 0.5 * duration_s, 1.5
    rising = np.abs(t - (start_s + half_s)) / half_s  # 1 at the triangle's ends, 0 at its bottom
    current = np.where((t >= start_s) & (t < start_s + 2.0 * half_s), -1.5 + 3.5 * rising, current)
    rpl = np.where((t // 4.0) % 3 == 0, 5e9, np.where((t // 4.0) % 3 == 1, 2e10, 6e10))
    return current, rpl


def _held_excitation(duration_s: float, seed: int) -> tuple[FloatArray, FloatArray]:
    """A current sweep 0.2..4 Hz around 4 mA, a ramp through zero, other load steps."""
    n = round(duration_s / TABLE_STEP_S) + 2
    t = np.arange(n) * TABLE_STEP_S
    sweep_s = 0.6 * duration_s
    phase = 2.0 * math.pi * (0.2 * t + 0.5 * (4.0 - 0.2) / sweep_s * t**2)
    current = np.where(t < sweep_s, 4.5 + 3.0 * np.sin(phase), 0.0)
    ramp = (t >= sweep_s) & (t < sweep_s + 0.5 * (duration_s - sweep_s))
    frac = (t - sweep_s) / (0.5 * (duration_s - sweep_s))
    current = np.where(ramp, 3.0 - 4.5 * frac, current)
    current = np.where(t >= sweep_s + 0.5 * (duration_s - sweep_s), 5.0, current)
    rpl = np.where((t // 3.0) % 2 == 0, 7.5e9, 4e10)
    return current, rpl


def _run(
    name: str,
    params: TruthParams,
    sensors: SensorModel,
    excitation: tuple[FloatArray, FloatArray],
    duration_s: float,
    seed: int,
    start: str = "settled",
) -> MeasuredRun:
    current, rpl = excitation
    states = simulate_truth(params, current, rpl, duration_s, seed, start=start)
    logged = log_signals(readings_of(states, params), sensors, seed)
    n = min(v.size for v in logged.values())
    time_s = np.arange(n, dtype=np.float64) * 1e-3
    inputs = {"valve_current_mA": current[::10][:n].copy(), "load_resistance_Nsm5": rpl[::10][:n].copy()}
    readings = {k: v[:n].copy() for k, v in logged.items() if k in LOGGED}
    return MeasuredRun(name, time_s, inputs, readings)


def _clean(
    run: MeasuredRun,
    params: TruthParams,
    sensors: SensorModel,
    excitation: tuple[FloatArray, FloatArray],
    duration_s: float,
    seed: int,
    start: str = "settled",
) -> dict[str, FloatArray]:
    """Noise-free readings of a rig on an excitation (oracle, effect size)."""
    current, rpl = excitation
    states = simulate_truth(params, current, rpl, duration_s, seed, start=start)
    logged = log_signals(readings_of(states, params), sensors, seed, noisy=False)
    return {k: v[: run.n] for k, v in logged.items()}


@dataclass
class CaseResult:
    case: str
    hidden: list[str]
    levels: list[float]
    verdict: str
    ranking: list[str]
    top1: bool | None
    top1_strict: bool | None
    top3: bool | None
    pair_found: bool | None
    false_alarm: bool | None
    effect_size: float
    detectable: bool
    visible_excess: float = math.nan  # max over signals of the held-out excess after the nominal re-fit
    param_errors: dict[str, float] = field(default_factory=dict)
    gap_nominal: float = math.nan
    gap_diagnosis: float = math.nan
    gap_oracle: float = math.nan
    closure_vs_oracle: float | None = None
    wall_s: float = 0.0
    error: str = ""
    family: str = "hst"
    start: str = "settled"


def case_rig(case: Case) -> tuple[TruthParams, SensorModel]:
    """The truth rig and transducers of a case: perturbed, its hidden effects applied."""
    rig = _perturbed(case.seed)
    sensors = SensorModel()
    for index, hidden in enumerate(case.hidden):
        if (hidden.effect_id, hidden.form) in LAWS:
            law = LAWS[hidden.effect_id, hidden.form]
            rig, sensors = law(hidden.level, law_generator(case.seed, index), rig, sensors)
            continue
        strength = FORMS[hidden.effect_id, hidden.form] if hidden.form else STRONG[hidden.effect_id]
        rig, sensors = strength(hidden.level, rig, sensors)
    return rig, sensors


def case_runs(case: Case, fit_s: float = 16.0, held_s: float = 10.0) -> tuple[MeasuredRun, MeasuredRun]:
    """The two logs of a case, as the diagnosis sees them: the fit run and the held-out run."""
    rig, sensors = case_rig(case)
    fit_exc = _controller_output(_fit_excitation(fit_s, case.seed))
    held_exc = _controller_output(_held_excitation(held_s, case.seed))
    run_a = _run(f"{case.name}/fit", rig, sensors, fit_exc, fit_s, case.seed, case.start)
    run_b = _run(f"{case.name}/held-out", rig, sensors, held_exc, held_s, case.seed + 1, case.start)
    return run_a, run_b


@dataclass
class CaseData:
    """What a case gives the diagnosis and its scoring: the rig's logs, the config the diagnosis
    is run against, and the noise-free held-out readings with and without the hidden effects."""

    plant: str
    config: ModelParams
    runs: tuple[MeasuredRun, MeasuredRun]  # fit, held-out
    oracle: dict[str, FloatArray]  # the hidden effects in their own forms, true parameters, noise-free
    without: dict[str, FloatArray] | None  # the same rig without them (None: nothing hidden)
    # (effect id, library parameter, true value) where the library and the truth share a parameter
    recoveries: list[tuple[str, str, float]] = field(default_factory=list)


def _hst_data(case: Case, fit_s: float, held_s: float) -> CaseData:
    rig, sensors = case_rig(case)
    held_exc = _controller_output(_held_excitation(held_s, case.seed))
    run_a, run_b = case_runs(case, fit_s, held_s)
    oracle = _clean(run_b, rig, sensors, held_exc, held_s, case.seed + 1, case.start)
    without = None
    if case.hidden:
        without = _clean(
            run_b, _perturbed(case.seed), SensorModel(), held_exc, held_s, case.seed + 1, case.start
        )
    recoveries = []
    for hidden in case.hidden:
        # a parameter is shared with the library's form of the truth's default family only
        shared = None if hidden.form else _recovery(hidden.effect_id, rig)
        if shared is not None:
            recoveries.append((hidden.effect_id, *shared))
    return CaseData("hst", HstParams(), (run_a, run_b), oracle, without, recoveries)


def _cylinder_data(case: Case) -> CaseData:
    hidden = tuple((h.effect_id, h.level, h.form) for h in case.hidden)
    runs = cylinder_case_runs(case.name, hidden, case.seed)
    _, oracle = cylinder_case_runs(case.name, hidden, case.seed, noisy=False)
    without = None
    if hidden:
        _, clean = cylinder_case_runs(case.name, hidden, case.seed, noisy=False, effects=False)
        without = clean.readings
    recoveries = []
    for effect_id, level, form in hidden:
        shared = None if form else cylinder_recovery(effect_id, level)
        if shared is not None:
            recoveries.append((effect_id, *shared))
    return CaseData("cylinder", CylinderParams(), runs, oracle.readings, without, recoveries)


def case_data(case: Case, fit_s: float = 16.0, held_s: float = 10.0) -> CaseData:
    """The logs and references of a case of either family (``Case.family``)."""
    if case.family in CYLINDER_FAMILIES:
        return _cylinder_data(case)  # its run lengths are the family's own
    return _hst_data(case, fit_s, held_s)


#: The readings the diagnosis compares, by plant (the hst's angle is not compared: ``rigs.hst.gap``).
_COMPARED = {"hst": tuple(s for s in LOGGED if s != "angle_rad")}


def hidden_effect_size(case: Case, held_s: float | None = None) -> float:
    """A case's effect size from the truth alone, as ``run_case`` scores it without a diagnosis: the
    held-out NRMSE (max over the compared readings, over each reading's range) between the rig with
    and without its hidden effects, noise-free (``held_s``: the held-out run's length, by default
    the benchmark's: 9.6 s on the hst, the cylinder family's own)."""
    if case.family in CYLINDER_FAMILIES:
        hidden = tuple((h.effect_id, h.level, h.form) for h in case.hidden)
        held = CYLINDER_HELD_OUT_RUN_S if held_s is None else held_s
        # the held-out run alone is compared: the fit run is drawn apart, and kept short
        _, with_effects = cylinder_case_runs(
            case.name, hidden, case.seed, noisy=False, fit_s=0.2, held_s=held
        )
        _, without = cylinder_case_runs(
            case.name, hidden, case.seed, noisy=False, effects=False, fit_s=0.2, held_s=held
        )
        a, b = with_effects.readings, without.readings
        signals: Sequence[str] = tuple(a)
    else:
        held_s = 9.6 if held_s is None else held_s
        rig, sensors = case_rig(case)
        excitation = _controller_output(_held_excitation(held_s, case.seed))
        runs = [
            log_signals(
                readings_of(simulate_truth(r, *excitation, held_s, case.seed + 1, start=case.start), r),
                s,
                case.seed + 1,
                noisy=False,
            )
            for r, s in ((rig, sensors), (_perturbed(case.seed), SensorModel()))
        ]
        a, b = runs
        signals = _COMPARED["hst"]
    return max(nrmse(a[s], b[s], signal_range(b[s], s)) for s in signals)


def run_case(
    case: Case, fit_s: float = 16.0, held_s: float = 10.0, options: Options | None = None
) -> CaseResult:
    """Generate, diagnose and score one case."""
    started = time.perf_counter()
    data = case_data(case, fit_s, held_s)
    run_b = data.runs[1]
    plant = gap_plant(data.plant)
    # the cases run in parallel processes already: the diagnosis fits its candidates in-process
    diagnosis: Diagnosis = diagnose(
        plant, data.config, list(data.runs), options or Options(quiet=True, workers=1)
    )
    signals = diagnosis.signals
    measured = run_b.readings
    # the oracle: the hidden effect in its own form with its true parameters, on the true rig,
    # noise-free; what is left between it and the log is the transducers' noise
    oracle = data.oracle
    gap_oracle = combined_gap({s: nrmse(measured[s], oracle[s][: run_b.n], name=s) for s in signals})
    if data.without is not None:
        without = data.without
        size = max(
            nrmse(oracle[s][: run_b.n], without[s][: run_b.n], signal_range(measured[s], s)) for s in signals
        )
    else:
        size = 0.0
    ids = [h.effect_id for h in case.hidden]
    ranking = [e.name for e in diagnosis.ranking]
    first = diagnosis.ranking[0] if diagnosis.ranking else None
    explained = diagnosis.verdict == "explained"
    result = CaseResult(
        case=case.name,
        hidden=ids,
        levels=[h.level for h in case.hidden],
        verdict=diagnosis.verdict,
        ranking=ranking,
        top1=None,
        top1_strict=None,
        top3=None,
        pair_found=None,
        false_alarm=None,
        effect_size=size,
        detectable=size >= DETECTABLE,
        gap_nominal=diagnosis.nominal_held_out.gap,
        gap_diagnosis=first.held_out.gap
        if (first is not None and explained)
        else diagnosis.nominal_held_out.gap,
        gap_oracle=gap_oracle,
        visible_excess=max(
            excess(v, diagnosis.floors[s]) for s, v in diagnosis.nominal_held_out.per_signal.items()
        ),
        family=case.family,
        start=case.start,
    )
    inside = [i for i in ids if i in TRUTH_EFFECTS]
    if not ids:
        result.false_alarm = explained
    elif len(inside) < len(ids) and not inside:
        # an effect outside the library: naming any library effect is a false explanation
        result.false_alarm = explained
    elif len(inside) < len(ids):
        # a model-form difference outside the library in one regime and a library effect in
        # another: the effect must be named, as an explanation of all or of its part
        named = diagnosis.verdict in ("explained", "partly_explained")
        result.top1 = bool(named and first is not None and inside[0] in first.effects)
        result.top1_strict = bool(named and first is not None and first.effects == (inside[0],))
        result.top3 = any(inside[0] in e.effects for e in diagnosis.ranking[:3])
    elif len(ids) == 1:
        truth_id = ids[0]
        result.top1 = bool(explained and first is not None and truth_id in first.effects)
        result.top1_strict = bool(explained and first is not None and first.effects == (truth_id,))
        result.top3 = any(truth_id in e.effects for e in diagnosis.ranking[:3])
    else:
        result.pair_found = bool(explained and first is not None and set(first.effects) == set(ids))
        result.top3 = all(any(i in e.effects for e in diagnosis.ranking[:3]) for i in ids)
    for effect_id, name, true_value in data.recoveries:
        entry = next((e for e in diagnosis.ranking if effect_id in e.effects), None)
        if entry is None:
            continue
        fitted = _recovered(name, entry.params)
        if fitted is not None and true_value != 0.0:
            result.param_errors[effect_id] = abs(fitted - true_value) / abs(true_value)
    possible = result.gap_nominal - result.gap_oracle
    if ids and all(i in TRUTH_EFFECTS for i in ids) and possible > 1e-4:
        result.closure_vs_oracle = (result.gap_nominal - result.gap_diagnosis) / possible
    result.wall_s = time.perf_counter() - started
    return result


def _run_indexed_case(pair: tuple[int, tuple[Case, float, float, Options | None]]) -> CaseResult:
    return _run_case_safe(pair[1])


def _run_case_safe(args: tuple[Case, float, float, Options | None]) -> CaseResult:
    case, fit_s, held_s, options = args
    try:
        return run_case(case, fit_s, held_s, options)
    except Exception as err:  # a failed case is scored as a miss, and says why
        return CaseResult(
            case.name,
            [h.effect_id for h in case.hidden],
            [h.level for h in case.hidden],
            "error",
            [],
            None,
            None,
            None,
            None,
            None,
            math.nan,
            False,
            error=f"{type(err).__name__}: {err}",
            family=case.family,
            start=case.start,
        )


def run_cases(
    cases: Sequence[Case],
    fit_s: float = 16.0,
    held_s: float = 10.0,
    workers: int = 2,
    progress: Callable[[CaseResult], None] | None = None,
    options: Options | None = None,
    scheduler: str | None = None,
    finished: Callable[[int, CaseResult], None] | None = None,
) -> list[CaseResult]:
    """Run the cases, ``workers`` at a time (processes: each case is independent); with
    ``scheduler`` as tasks on that Dask cluster instead (``hil_plant.campaign.engine``), its
    workers as many as it has. The results are in the cases' order either way, so the summary's
    figures do not depend on which finished first; ``progress`` sees them as they finish, and
    ``finished`` sees each with its index among ``cases``."""
    jobs = [(case, fit_s, held_s, options) for case in cases]

    def report(index: int, result: CaseResult) -> None:
        if finished:
            finished(index, result)
        if progress:
            progress(result)

    results: list[CaseResult] = []
    if scheduler is not None:
        from hil_plant.campaign.engine import Engine

        by_index: dict[int, CaseResult] = {}
        with Engine(scheduler, where="bench gap") as engine:
            for (index, job), result, error in engine.unordered(_run_indexed_case, list(enumerate(jobs))):
                # a case lost on the cluster is scored here, never dropped
                by_index[index] = result if error is None and result is not None else _run_case_safe(job)
                report(index, by_index[index])
        return [by_index[i] for i in range(len(jobs))]
    if workers <= 1:
        for index, job in enumerate(jobs):
            results.append(_run_case_safe(job))
            report(index, results[-1])
        return results
    context = multiprocessing.get_context("fork")
    with context.Pool(workers) as pool:
        for index, result in enumerate(pool.imap(_run_case_safe, jobs)):
            results.append(result)
            report(index, result)
    return results


def _rate(values: Sequence[bool | None]) -> float | None:
    present = [bool(v) for v in values if v is not None]
    return round(sum(present) / len(present), 4) if present else None


def summarise(results: Sequence[CaseResult]) -> dict[str, Any]:
    """The benchmark figures (module docstring)."""
    outside = [r for r in results if r.hidden and all(i not in TRUTH_EFFECTS for i in r.hidden)]
    # a model-form difference outside the library with a library effect elsewhere
    mixed = [
        r
        for r in results
        if any(i not in TRUTH_EFFECTS for i in r.hidden) and any(i in TRUTH_EFFECTS for i in r.hidden)
    ]
    singles = [r for r in results if len(r.hidden) == 1 and r not in outside]
    above = [r for r in singles if r.detectable]
    clean = [r for r in results if not r.hidden]
    pairs = [r for r in results if len(r.hidden) == 2 and r not in mixed]
    errors = [e for r in results for e in r.param_errors.values()]
    closures = [r.closure_vs_oracle for r in results if r.closure_vs_oracle is not None and r.detectable]
    # sub-threshold cases explained by a wrong effect are false explanations too
    wrong_below = [bool(r.verdict == "explained" and not r.top1) for r in singles if not r.detectable]
    per_effect: dict[str, dict[str, Any]] = {}
    for r in singles:
        item = per_effect.setdefault(r.hidden[0], {"cases": 0, "top1": 0, "top3": 0, "sizes": []})
        item["cases"] += 1
        item["top1"] += int(bool(r.top1))
        item["top3"] += int(bool(r.top3))
        item["sizes"].append(round(r.effect_size, 4))
    return {
        "cases": len(results),
        "single_cases": len(singles),
        "single_above_threshold": len(above),
        "detectable_nrmse": DETECTABLE,
        "top1_above_threshold": _rate([r.top1 for r in above]),
        # the effect still shows after the nominal re-fit (a load friction that acts as a higher
        # Coulomb torque is drift of Tst, not a missing effect the data can show)
        "top1_visible": _rate([r.top1 for r in above if r.visible_excess >= 0.01]),
        "single_visible": len([r for r in above if r.visible_excess >= 0.01]),
        "top1_above_2pct": _rate([r.top1 for r in singles if r.effect_size >= 0.02]),
        "single_above_2pct": len([r for r in singles if r.effect_size >= 0.02]),
        "top1_above_5pct": _rate([r.top1 for r in singles if r.effect_size >= 0.05]),
        "single_above_5pct": len([r for r in singles if r.effect_size >= 0.05]),
        "top1_strict_above_threshold": _rate([r.top1_strict for r in above]),
        "top3_above_threshold": _rate([r.top3 for r in above]),
        "top1_all_single": _rate([r.top1 for r in singles]),
        "top3_all_single": _rate([r.top3 for r in singles]),
        "false_alarm_rate": _rate([r.false_alarm for r in clean]),
        # a clean rig called unexplained names no effect, but it still says a gap is there
        "clean_no_gap_rate": _rate([r.verdict == "no_gap" for r in clean]),
        "wrong_explanation_below_threshold": _rate(wrong_below),
        "clean_cases": len(clean),
        "outside_library_unexplained": _rate([r.verdict == "unexplained" for r in outside]),
        "outside_library_cases": len(outside),
        "model_form_effect_named": _rate([r.top1 for r in mixed]),
        "model_form_cases": len(mixed),
        "pair_found": _rate([r.pair_found for r in pairs]),
        "pair_both_in_top3": _rate([r.top3 for r in pairs]),
        "param_error_median": round(float(np.median(errors)), 4) if errors else None,
        "param_error_cases": len(errors),
        "gap_closure_vs_oracle_median": round(float(np.median(closures)), 4) if closures else None,
        "gap_closure_cases": len(closures),
        "errors": [f"{r.case}: {r.error}" for r in results if r.error],
        "per_effect": per_effect,
        "wall_s_per_case_median": round(float(np.median([r.wall_s for r in results])), 2)
        if results
        else None,
    }


def summarise_families(results: Sequence[CaseResult]) -> dict[str, dict[str, Any]]:
    """The figures of each case family on its own (``FAMILIES``), for the families present."""
    present = [f for f in FAMILIES if any(r.family == f for r in results)]
    return {family: summarise([r for r in results if r.family == family]) for family in present}
