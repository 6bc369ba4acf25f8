"""The cylinder family of the blind benchmark: cases from the cylinder truth simulator
(``hil_plant.bench.gap_truth_cylinder``), each with its own randomly drawn excitations and its own
start, diagnosed against the shipped cylinder config.

A case's rig has its nominal parameters perturbed by up to +-3 % (valve flow and lag, volumes, bulk
modulus, pump flow, friction; the piston's areas by +-0.3 %), 0 or 1 hidden effect at a level of
its strong magnitude (``CYLINDER_STRONG``), and two logs: a fit run (12 s) and a held-out run
(8 s), each drawn at random from command steps between random levels, steps with load-force steps
on top, and sweeps through zero; the step runs have a fast move out and back about every 4 s, at
30-60 % for 20-50 ms, which draws more than the pump delivers. A run starts settled (the valve
shut, the piston held), at the drive enable (the chambers not yet balanced) or mid-motion
(``gap_truth_cylinder.STARTS``), the case's seed choosing which. The ``cylinder_forms`` family hides
an effect in another physical family than the default one (``CYLINDER_FORMS``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from hil_plant.bench.gap_truth import SensorModel, law_generator, log_signals
from hil_plant.bench.gap_truth_cylinder import (
    STARTS,
    TRANSDUCERS,
    CylinderTruthParams,
    cylinder_excitation,
    cylinder_readings,
    simulate_cylinder_truth,
)
from hil_plant.gap.data import MeasuredRun

FIT_RUN_S = 12.0
HELD_OUT_RUN_S = 8.0
#: the nominal parameters a case perturbs by up to +-3 %; the piston's areas by up to +-0.3 % (a
#: machined bore and rod: the rig's areas are known far better than its oil, valve and seals)
PERTURBED = ("Qn", "V01", "V02", "beta", "Qs", "Fc", "visc", "tau")
PERTURBED_FINE = ("A1", "A2")
#: the fit run's excitation kinds, and the held-out run's (another kind, or the same with new draws)
FIT_KINDS = ("steps", "load_steps")
HELD_KINDS = ("sweep", "steps", "load_steps")

CylinderStrength = Callable[
    [float, CylinderTruthParams, SensorModel], tuple[CylinderTruthParams, SensorModel]
]
_r = dataclasses.replace

#: How the truth makes each hidden effect at a level (1: a clearly visible magnitude on +-2..5 %
#: commands; a worn pump only in the fast moves, where the pump is drawn down), in the truth's own
#: forms (``gap_truth_cylinder``'s table).
CYLINDER_STRONG: dict[str, CylinderStrength] = {
    "valve_dead_band": lambda level, p, s: (_r(p, overlap=0.015 * level), s),
    "friction_stiction": lambda level, p, s: (_r(p, lugre_excess_N=60.0 * level), s),
    "bulk_modulus": lambda level, p, s: (_r(p, air_fraction=0.03 * level), s),
    "valve_dynamics": lambda level, p, s: (_r(p, pilot_tau_s=8.0e-3 * level, spool_slew_1_s=3.0 / level), s),
    "leakage_change": lambda level, p, s: (_r(p, seal_leak_m3_s_Pa=1.0e-11 * level), s),
    "supply_pressure_droop": lambda level, p, s: (_r(p, pump_wear=0.35 * level), s),
    "load_friction": lambda level, p, s: (_r(p, load_yield_N=60.0 * level), s),
    "drive_current_noise": lambda level, p, s: (_r(p, mains_pct=0.6 * level), s),
    "sensor_delay": lambda level, p, s: (
        p,
        _r(s, delay_samples={"velocity_mm_s": round(60 * level), "p_a_bar": round(40 * level)}),
    ),
    "sensor_bias_gain": lambda level, p, s: (
        p,
        _r(
            s,
            gain={"p_a_bar": 1.0 + 0.05 * level},
            bias={"p_a_bar": 1.0 * level},
            quadratic={"p_a_bar": 0.005},
        ),
    ),
}


#: The same effects in their other physical families, each formed otherwise than the library's form
#: of that family: (effect id, form) -> strength.
CYLINDER_FORMS: dict[tuple[str, str], CylinderStrength] = {
    # a supply hose losing 10 bar (level 0.5) or 20 bar (level 1) at 6 l/min, two fifths of it
    # laminar (the library's line is turbulent alone): the few per cent of the steps draw a tenth of
    # that flow, so it shows in the fast moves alone
    ("supply_pressure_droop", "line"): lambda level, p, s: (
        _r(p, line_laminar_Pa_s_m3=8.0e5 * level / 1.0e-4, line_turbulent_Pa_s2_m6=12.0e5 * level / 1.0e-8),
        s,
    ),
    # a bladder accumulator of 0.02 l (level 0.5) or 0.04 l (level 1) of gas at its 30 bar
    # precharge: at the relief setting it holds about half that, and a fast move draws on it
    # instead of on the 0.1 l of oil at the pump, so the supply sags a few bar where it sagged 30
    ("supply_pressure_droop", "accumulator"): lambda level, p, s: (
        _r(p, accumulator_gas_m3=4.0e-5 * level, accumulator_precharge_Pa=30.0e5),
        s,
    ),
}


CylinderLaw = Callable[
    [float, np.random.Generator, CylinderTruthParams, SensorModel], tuple[CylinderTruthParams, SensorModel]
]


def _u(rng: np.random.Generator, low: float, high: float) -> float:
    return float(rng.uniform(low, high))


def _sign(rng: np.random.Generator) -> float:
    return 1.0 if rng.uniform() < 0.5 else -1.0


def _asymmetric_lap(
    level: float, rng: np.random.Generator, p: CylinderTruthParams, s: SensorModel
) -> tuple[CylinderTruthParams, SensorModel]:
    heavy = level * _u(rng, 0.012, 0.02)
    light = heavy * _u(rng, 0.0, 0.4)
    if rng.uniform() < 0.5:
        return _r(p, overlap=heavy, lap_negative=light), s
    return _r(p, overlap=light, lap_negative=heavy), s


def _asymmetric_stiction(
    level: float, rng: np.random.Generator, p: CylinderTruthParams, s: SensorModel
) -> tuple[CylinderTruthParams, SensorModel]:
    heavy = level * _u(rng, 50.0, 90.0)
    light = heavy * _u(rng, 0.0, 0.4)
    extending, retracting = (heavy, light) if rng.uniform() < 0.5 else (light, heavy)
    return (
        _r(
            p,
            stribeck_excess_N=extending,
            stribeck_excess_reverse_N=retracting,
            stribeck_speed_m_s=_u(rng, 0.005, 0.02),
        ),
        s,
    )


def _hose_wall(
    level: float, rng: np.random.Generator, p: CylinderTruthParams, s: SensorModel
) -> tuple[CylinderTruthParams, SensorModel]:
    # the hoses' compliance at 30 bar 0.7..1.8 times that of the bore side's oil at mid-stroke
    stiffening = _u(rng, 20.0e5, 60.0e5)
    oil = (p.V01 + 0.5 * p.A1 * p.stroke) / p.beta
    at_30_bar = level * _u(rng, 0.7, 1.8) * oil
    return _r(
        p, hose_compliance_m3_Pa=at_30_bar * (1.0 + 30.0e5 / stiffening), hose_stiffening_Pa=stiffening
    ), s


def _relief_override(
    level: float, rng: np.random.Generator, p: CylinderTruthParams, s: SensorModel
) -> tuple[CylinderTruthParams, SensorModel]:
    # a soft relief spring: the same pressure at the pump's full flow, 8..18 bar less with none over it
    extra = level * _u(rng, 8.0e5, 18.0e5)
    return _r(p, crack=p.crack - extra, override=p.override + extra), s


def _pressure_loaded(
    level: float, rng: np.random.Generator, p: CylinderTruthParams, s: SensorModel
) -> tuple[CylinderTruthParams, SensorModel]:
    # the yield force 40..80 N where the two chambers' pressures add to 40 bar
    per_Pa = level * _u(rng, 40.0, 80.0) / 40.0e5
    return _r(p, load_yield_per_Pa=per_Pa, load_yield_travel_m=_u(rng, 1.0e-4, 5.0e-4)), s


def _position_scale(
    level: float, rng: np.random.Generator, p: CylinderTruthParams, s: SensorModel
) -> tuple[CylinderTruthParams, SensorModel]:
    gain = 1.0 + _sign(rng) * level * _u(rng, 0.02, 0.05)
    bias = _sign(rng) * level * _u(rng, 0.3, 1.0)
    return p, _r(s, gain={"position_mm": gain}, bias={"position_mm": bias})


#: The effects of ``CYLINDER_STRONG`` in further laws (the ``cylinder_laws`` family;
#: ``gap_truth_cylinder``'s second table), each drawing its own parameters within physical ranges
#: from the case's ``law_generator``. A level scales the law's size; at level 0 each is the bare rig.
CYLINDER_LAWS: dict[tuple[str, str], CylinderLaw] = {
    ("valve_dead_band", "asymmetric_lap"): _asymmetric_lap,
    ("valve_dead_band", "soft_lap"): lambda level, rng, p, s: (
        _r(p, soft_lap=level * _u(rng, 0.02, 0.04)),
        s,
    ),
    ("friction_stiction", "stribeck_exponent"): lambda level, rng, p, s: (
        _r(
            p,
            stribeck_excess_N=level * _u(rng, 40.0, 80.0),
            stribeck_speed_m_s=_u(rng, 0.005, 0.02),
            stribeck_exponent=_u(rng, 0.4, 0.75),
        ),
        s,
    ),
    ("friction_stiction", "asymmetric"): _asymmetric_stiction,
    ("bulk_modulus", "rod_side_air"): lambda level, rng, p, s: (
        _r(p, air_rod_fraction=level * _u(rng, 0.04, 0.08), air_exponent=_u(rng, 1.0, 1.4)),
        s,
    ),
    ("bulk_modulus", "hose_wall"): _hose_wall,
    # a pilot stage of 15..30 Hz at level 1 (faster at lower levels, none at 0), damping 0.25..0.5
    ("valve_dynamics", "second_order"): lambda level, rng, p, s: (
        _r(
            p,
            spool_wn_rad_s=2.0 * math.pi * _u(rng, 15.0, 30.0) / level if level > 0.0 else 0.0,
            spool_zeta=_u(rng, 0.25, 0.5),
        ),
        s,
    ),
    ("valve_dynamics", "hysteresis"): lambda level, rng, p, s: (
        _r(p, hysteresis_pct=level * _u(rng, 0.5, 1.0), hysteresis_tau_s=_u(rng, 1.0e-3, 3.0e-3)),
        s,
    ),
    ("leakage_change", "turbulent_port_a"): lambda level, rng, p, s: (
        _r(p, port_a_leak_m3_s=level * _u(rng, 1.5e-5, 3.0e-5)),
        s,
    ),
    ("leakage_change", "power_seal"): lambda level, rng, p, s: (
        _r(p, seal_power_m3_s=level * _u(rng, 1.5e-5, 3.0e-5), seal_exponent=_u(rng, 0.55, 0.85)),
        s,
    ),
    # the corner power 35..55 % of what the pump delivers at its relief setting (level 1)
    ("supply_pressure_droop", "power_limited"): lambda level, rng, p, s: (
        _r(p, pump_power_W=_u(rng, 0.35, 0.55) * p.Qs * p.crack / level if level > 0.0 else 0.0),
        s,
    ),
    ("supply_pressure_droop", "relief_override"): _relief_override,
    ("load_friction", "maxwell_slip"): lambda level, rng, p, s: (
        _r(p, slip_yield_N=level * _u(rng, 40.0, 80.0), slip_travel_m=_u(rng, 1.0e-4, 5.0e-4)),
        s,
    ),
    ("load_friction", "pressure_loaded"): _pressure_loaded,
    ("drive_current_noise", "chopper"): lambda level, rng, p, s: (
        _r(p, chopper_pct=level * _u(rng, 2.0, 3.5), chopper_hz=_u(rng, 30.0, 80.0)),
        s,
    ),
    ("drive_current_noise", "proportional"): lambda level, rng, p, s: (
        _r(p, ripple_fraction=level * _u(rng, 0.15, 0.3), ripple_hz=float(rng.choice([50.0, 60.0]))),
        s,
    ),
    ("sensor_delay", "lag"): lambda level, rng, p, s: (
        p,
        _r(
            s,
            lag_s={
                "velocity_mm_s": level * _u(rng, 4.0e-3, 10.0e-3),
                "p_b_bar": level * _u(rng, 2.0e-3, 6.0e-3),
            },
        ),
    ),
    ("sensor_delay", "position_delay"): lambda level, rng, p, s: (
        p,
        _r(
            s,
            delay_samples={
                "position_mm": round(level * _u(rng, 40.0, 100.0)),
                "p_b_bar": round(level * _u(rng, 40.0, 100.0)),
            },
        ),
    ),
    ("sensor_bias_gain", "saturating"): lambda level, rng, p, s: (
        p,
        _r(
            s,
            saturation={"p_b_bar": level * _u(rng, 1.0 / 120.0, 1.0 / 60.0)},
            bias={"p_b_bar": level * _u(rng, 0.3, 1.0)},
        ),
    ),
    ("sensor_bias_gain", "position_scale"): _position_scale,
}


@dataclasses.dataclass(frozen=True)
class CylinderDraw:
    """What a case's seed draws: the perturbed rig, the runs' excitation kinds and the start."""

    rig: CylinderTruthParams
    fit_kind: str
    held_kind: str
    start: str
    position_m: float


def draw(seed: int) -> CylinderDraw:
    rng = np.random.default_rng(seed)
    base = CylinderTruthParams()
    changes = {name: getattr(base, name) * (1.0 + rng.uniform(-0.03, 0.03)) for name in PERTURBED}
    changes.update(
        {name: getattr(base, name) * (1.0 + rng.uniform(-0.003, 0.003)) for name in PERTURBED_FINE}
    )
    return CylinderDraw(
        rig=_r(base, **changes),
        fit_kind=str(rng.choice(FIT_KINDS)),
        held_kind=str(rng.choice(HELD_KINDS)),
        start=str(rng.choice(STARTS)),
        position_m=float(rng.uniform(0.08, 0.12)),
    )


def _logged(
    name: str,
    rig: CylinderTruthParams,
    sensors: SensorModel,
    kind: str,
    duration_s: float,
    seed: int,
    start: str,
    position_m: float,
    noisy: bool = True,
) -> MeasuredRun:
    command, force = cylinder_excitation(kind, duration_s, np.random.default_rng(seed + 1))
    # a digital controller's output: each 1 ms frame's value held (what its log records too)
    command = np.repeat(command[::10], 10)[: command.size]
    force = np.repeat(force[::10], 10)[: force.size]
    states = simulate_cylinder_truth(rig, command, force, duration_s, start=start, position_m=position_m)
    logged = log_signals(cylinder_readings(states), sensors, seed, noisy=noisy, transducers=TRANSDUCERS)
    n = min(v.size for v in logged.values())
    inputs = {
        "valve_cmd_pct": command[::10][:n].copy(),
        "load_mass_kg": np.full(n, rig.mass),
        "load_force_N": force[::10][:n].copy(),
        "position_setpoint_mm": np.full(n, 100.0),
    }
    readings = {k: v[:n].copy() for k, v in logged.items()}
    return MeasuredRun(name, np.arange(n, dtype=np.float64) * 1e-3, inputs, readings)


def cylinder_case_runs(
    name: str,
    hidden: tuple[tuple[str, float, str], ...],
    seed: int,
    noisy: bool = True,
    effects: bool = True,
    fit_s: float = FIT_RUN_S,
    held_s: float = HELD_OUT_RUN_S,
) -> tuple[MeasuredRun, MeasuredRun]:
    """The fit and held-out logs of a case, each hidden effect (id, level, form: "" the default
    family) at its level (``noisy=False``: the transducers' dynamics and calibration only;
    ``effects=False``: the same rig and runs without the hidden effects)."""
    drawn = draw(seed)
    rig, sensors = drawn.rig, SensorModel()
    if effects:
        for index, (effect_id, level, form) in enumerate(hidden):
            if (effect_id, form) in CYLINDER_LAWS:
                law = CYLINDER_LAWS[effect_id, form]
                rig, sensors = law(level, law_generator(seed, index), rig, sensors)
                continue
            strength = CYLINDER_FORMS[effect_id, form] if form else CYLINDER_STRONG[effect_id]
            rig, sensors = strength(level, rig, sensors)
    fit = _logged(
        f"{name}/fit", rig, sensors, drawn.fit_kind, fit_s, seed, drawn.start, drawn.position_m, noisy
    )
    held = _logged(
        f"{name}/held-out",
        rig,
        sensors,
        drawn.held_kind,
        held_s,
        seed + 1,
        drawn.start,
        drawn.position_m,
        noisy,
    )
    return fit, held


def cylinder_recovery(effect_id: str, hidden_level: float) -> tuple[str, float] | None:
    """(library parameter, truth value) where the library and the truth share a parameter."""
    if effect_id == "load_friction":
        return "gap_load_yield_N", 60.0 * hidden_level
    return None
