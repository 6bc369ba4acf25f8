"""``friction_stiction`` in its second form, the seals' bristles (LuGre), on the cylinder's piston and
the hst shaft: sliding steadily it is the static Stribeck map, at rest it holds a force below the
breakaway on the bristles' spring instead of creeping, and the diagnosis screens and fits it apart
from the static map. And the effects' fits
started again from the config's nominal values where a kept re-fit half-absorbed the effect."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

import hil_plant.gap.fits as diagnosis_module
from hil_plant.effects.friction_stiction import lugre_level, lugre_rate, stribeck_excess
from hil_plant.gap.effects import FitParam, PlantEffect
from hil_plant.gap.plants import plant_effects
from hil_plant.gap.rank import Entry, HeldOut
from hil_plant.gap.screen import _points
from hil_plant.rigs.cylinder import effects as cylinder_effects
from hil_plant.rigs.cylinder.equations import CylinderParams
from hil_plant.rigs.hst import effects as hst_effects
from hil_plant.rigs.hst.equations import HstParams

COULOMB_N, EXCESS_N, V_STRIBECK_M_S, V_REG_M_S = 15.0, 40.0, 0.01, 5.0e-3
SIGMA0_N_M, SIGMA1_NS_M = 1.0e6, 1.0e3


@dataclass(frozen=True)
class _Rig:
    """One rig's friction in the units of its motion: a piston's (N, m/s) or a shaft's (N m, rad/s)."""

    attach: Any
    params: Any
    speed_state: str
    bristle_state: str
    unit: str  # of the effect parameters' names: "N" or "Nm"
    speed_unit: str  # "m_s" or "rad_s"
    stiffness_unit: str  # "N_m" or "Nm_rad"
    damping_unit: str  # "Ns_m" or "Nms_rad"
    coulomb: float
    v_reg: float
    inertia: float  # the moving mass, kg, or the shaft's inertia, kg m^2
    excess: float
    v_stribeck: float
    sigma0: float
    sigma1: float
    fixed: dict[str, float]  # states set for the derivative (a piston away from its end stops)

    def effect(self, bristles: bool) -> dict[str, float]:
        if not bristles:
            return {
                f"gap_stiction_excess_{self.unit}": self.excess,
                f"gap_stribeck_speed_{self.speed_unit}": self.v_stribeck,
            }
        return {
            f"gap_bristle_excess_{self.unit}": self.excess,
            f"gap_stribeck_speed_{self.speed_unit}": self.v_stribeck,
            f"gap_bristle_stiffness_{self.stiffness_unit}": self.sigma0,
            f"gap_bristle_damping_{self.damping_unit}": self.sigma1,
        }


RIGS = {
    "cylinder": _Rig(
        cylinder_effects.attach, CylinderParams(pid_enabled=False), "velocity_m_s", "bristle_force_N",
        "N", "m_s", "N_m", "Ns_m", COULOMB_N, V_REG_M_S, 1.0, EXCESS_N, V_STRIBECK_M_S,
        SIGMA0_N_M, SIGMA1_NS_M, {"position_m": 0.1},
    ),
    # the piston under the model's default load of 1 kg; the shaft: Coulomb 2.5 N m, regularised
    # over 0.05 rad/s, the motor's and pump's 0.014 kg m^2
    "hst": _Rig(
        hst_effects.attach, HstParams(), "omega_rad_s", "bristle_torque_Nm", "Nm", "rad_s", "Nm_rad",
        "Nms_rad", 2.5, 0.05, 0.014, 5.0, 1.5, 3.0e3, 2.0, {},
    ),
}  # fmt: skip


def _composed(
    rig: _Rig, values: dict[str, float] | None = None, effects: tuple[str, ...] = ("friction_stiction",)
) -> tuple[Any, Any]:
    composed = rig.attach(list(effects))
    params = composed.model.params_type(**{**vars(rig.params), **(values or {})})
    return composed, params


def _acceleration(
    composed: Any, params: Any, speed: float, bristle: float, rig: _Rig = RIGS["cylinder"]
) -> tuple[float, float]:
    """(the piston's or shaft's acceleration, the bristles' rate) at a speed and bristle force."""
    model = composed.model
    u = np.asarray(model.input_defaults, dtype=np.float64)
    x = np.asarray(model.initial_guess(params, u), dtype=np.float64)
    names = model.state_names
    for state, value in rig.fixed.items():
        x[names.index(state)] = value
    x[names.index(rig.speed_state)] = speed
    if rig.bristle_state in names:
        x[names.index(rig.bristle_state)] = bristle
    dxdt = np.empty(model.n_states)
    composed.functions["derivative"](x, u, params.to_array(), dxdt)
    rate = dxdt[names.index(rig.bristle_state)] if rig.bristle_state in names else 0.0
    return float(dxdt[names.index(rig.speed_state)]), float(rate)


@pytest.mark.parametrize(
    ("rig_name", "speed_scale"), [("cylinder", V_STRIBECK_M_S), ("hst", 1.5)], ids=["cylinder", "hst"]
)
@pytest.mark.parametrize("speed_ratio", [0.4, 1.2, -3.0, 20.0])
def test_sliding_steadily_the_bristles_give_the_static_map(
    rig_name: str, speed_scale: float, speed_ratio: float
) -> None:
    rig = RIGS[rig_name]
    speed = speed_ratio * speed_scale
    bristle, p_b = _composed(rig, rig.effect(bristles=True))
    static, p_s = _composed(rig, rig.effect(bristles=False))
    level = lugre_level(speed, rig.coulomb, rig.excess, rig.v_stribeck)
    a_bristle, rate = _acceleration(bristle, p_b, speed, math.copysign(level, speed), rig)
    a_static, _ = _acceleration(static, p_s, speed, 0.0, rig)
    assert rate == pytest.approx(0.0, abs=1e-6)
    # the static map's Coulomb and breakaway terms turn with tanh(v / v_reg), the bristles' with
    # sign(v): they part only within a few v_reg of zero
    apart = (rig.coulomb + rig.excess * math.exp(-((speed / rig.v_stribeck) ** 2))) * (
        1.0 - math.tanh(abs(speed) / rig.v_reg)
    )
    assert a_bristle == pytest.approx(a_static, abs=1.01 * apart / rig.inertia + 1e-9)
    # and the form acts: both differ from the rig without it near the breakaway
    if abs(speed_ratio) < 2.0:
        bare, p_bare = _composed(rig, effects=())
        a_bare, _ = _acceleration(bare, p_bare, speed, 0.0, rig)
        assert abs(a_bristle - a_bare) > 0.2 * rig.excess / rig.inertia


@pytest.mark.parametrize("rig_name", ["cylinder", "hst"])
def test_at_its_null_value_the_bristle_form_leaves_the_rigs_coulomb_friction(rig_name: str) -> None:
    rig = RIGS[rig_name]
    bristle, p_b = _composed(rig)
    bare, p_bare = _composed(rig, effects=())
    for speed in (0.0, 0.2 * rig.v_stribeck, -5.0 * rig.v_stribeck):
        a, rate = _acceleration(bristle, p_b, speed, 0.2 * rig.coulomb, rig)
        assert rate == 0.0
        assert a == _acceleration(bare, p_bare, speed, 0.0, rig)[0]


def _held_mass(force_N: float, bristles: bool, t_s: float = 0.5, dt_s: float = 2.0e-6) -> float:
    """Travel of 10 kg pushed by ``force_N`` from rest, on the bristles or on the static map."""
    mass, x, v, w = 10.0, 0.0, 0.0, 0.0
    for _ in range(round(t_s / dt_s)):
        if bristles:
            level = lugre_level(v, COULOMB_N, EXCESS_N, V_STRIBECK_M_S)
            rate = lugre_rate(w, v, level, SIGMA0_N_M)
            friction = w + SIGMA1_NS_M / SIGMA0_N_M * rate
            w += rate * dt_s
        else:
            friction = COULOMB_N * math.tanh(v / V_REG_M_S) + stribeck_excess(
                v, EXCESS_N, V_STRIBECK_M_S, V_REG_M_S
            )
        v += (force_N - friction) / mass * dt_s
        x += v * dt_s
    return x


def test_below_the_breakaway_the_bristles_hold_where_the_static_map_creeps() -> None:
    # 20 N: above the 15 N Coulomb level, and below the 55 N breakaway even with the step's overshoot
    early, late = _held_mass(20.0, bristles=True, t_s=0.2), _held_mass(20.0, bristles=True, t_s=0.5)
    # on the bristles the mass comes to rest on their deflection, tens of micrometres
    assert 0.0 < early < 1.0e-4 and abs(late - early) < 1.0e-6
    # the regularised static map cannot hold a force above its Coulomb level at rest: it creeps
    creep = _held_mass(20.0, bristles=False, t_s=0.5) - _held_mass(20.0, bristles=False, t_s=0.2)
    assert creep > 1.0e-4
    # above the breakaway the bristles let go and the mass slides
    assert _held_mass(80.0, bristles=True, t_s=0.2) > 0.05


@pytest.mark.parametrize("rig_name", ["cylinder", "hst"])
def test_the_screen_probes_each_form_with_its_own_shapes(rig_name: str) -> None:
    rig = RIGS[rig_name]
    attachments = cylinder_effects.ATTACHMENTS if rig_name == "cylinder" else hst_effects.ATTACHMENTS
    effect = plant_effects(attachments)["friction_stiction"]
    names = rig.effect(bristles=True)
    excess, stiffness_name = f"gap_stiction_excess_{rig.unit}", f"gap_bristle_stiffness_{rig.stiffness_unit}"
    assert effect.alternatives
    points = [point for group in _points(effect, []) for point in group]
    static = [pt for pt in points if excess in pt]
    bristle = [pt for pt in points if f"gap_bristle_excess_{rig.unit}" in pt]
    assert len(static) >= 2 and all(stiffness_name not in pt for pt in static)
    stiffness = sorted({pt[stiffness_name] for pt in bristle})
    # each of the static map's points once more at each bristle stiffness
    assert len(bristle) == len(static) * len(stiffness) and len(stiffness) >= 3
    assert all(b / a <= 3.5 for a, b in itertools.pairwise(stiffness))
    assert {p.name for p in effect.shapes_of(excess)} == {
        f"gap_stribeck_speed_{rig.speed_unit}",
        "gap_stribeck_exponent",
    }
    assert set(names) <= {p.name for p in effect.params}


def _held(gap: float) -> HeldOut:
    return HeldOut({"velocity_mm_s": gap}, {}, gap, gap, np.zeros(1))


def _fits(nominal: tuple[FitParam, ...], held: HeldOut) -> Any:
    """The fits' stage with nothing to simulate: the held-out score and the fits are stood in."""
    evaluator: Any = None
    return diagnosis_module.Fits(
        evaluator, [], nominal, [], {}, [], diagnosis_module.Options(quiet=True), held
    )


def _entry(params: dict[str, float], nominal: dict[str, float], gap: float) -> Entry:
    return Entry(("friction_stiction",), params, {}, nominal, _held(gap), 1.0, 2.0)


def test_a_fit_stuck_in_the_re_fits_drift_is_fitted_again_from_the_config(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    nominal = (
        FitParam("coulomb_N", "N", 15.0, 0.0, 100.0),
        FitParam("viscous_Ns_m", "N s/m", 150.0, 75.0, 300.0),
    )
    effect = PlantEffect("friction_stiction", (FitParam("gap_bristle_excess_N", "N", 0.0, 0.0, 100.0),))
    drifted = _entry({"gap_bristle_excess_N": 40.0}, {"coulomb_N": 28.0, "viscous_Ns_m": 75.0}, 0.06)
    settled = _entry({"gap_bristle_excess_N": 30.0}, {"coulomb_N": 15.0, "viscous_Ns_m": 150.0}, 0.05)
    scored: list[dict[str, float]] = []

    def score(evaluator: Any, segments: Any, values: dict[str, float], floors: Any, regimes: Any) -> HeldOut:
        scored.append(dict(values))
        return _held(0.03)

    refit = _entry({"gap_bristle_excess_N": 58.0}, {"coulomb_N": 16.0, "viscous_Ns_m": 151.0}, 0.02)
    stages: list[list[Any]] = []
    fits = _fits(nominal, drifted.held_out)
    monkeypatch.setattr(diagnosis_module, "held_out_score", score)

    def stage(name: str, jobs: list[Any]) -> list[Entry]:
        stages.append(list(jobs))
        return [refit]

    monkeypatch.setattr(fits, "stage", stage)
    jobs: list[tuple[list[PlantEffect], dict[str, float]]] = [([effect], {}), ([effect], {})]
    chosen = fits._from_config(jobs, [drifted, settled])
    # only the fit whose nominal values drifted is scored from the config, and fitted again there
    assert scored == [{"gap_bristle_excess_N": 40.0, "coulomb_N": 15.0, "viscous_Ns_m": 150.0}]
    assert stages == [[([effect], {"coulomb_N": 15.0, "viscous_Ns_m": 150.0, "gap_bristle_excess_N": 40.0})]]
    assert chosen == [refit, settled]


def test_a_fit_from_the_config_that_does_worse_on_held_out_data_is_not_taken(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    nominal = (FitParam("coulomb_N", "N", 15.0, 0.0, 100.0),)
    effect = PlantEffect("friction_stiction", (FitParam("gap_bristle_excess_N", "N", 0.0, 0.0, 100.0),))
    drifted = _entry({"gap_bristle_excess_N": 40.0}, {"coulomb_N": 28.0}, 0.04)
    fits = _fits(nominal, drifted.held_out)
    better_reset = _held(0.03)
    monkeypatch.setattr(diagnosis_module, "held_out_score", lambda *a: better_reset)
    monkeypatch.setattr(fits, "stage", lambda name, jobs: [_entry({}, {"coulomb_N": 15.0}, 0.05)])
    assert fits._from_config([([effect], {})], [drifted]) == [drifted]
    worse_reset = _held(0.05)
    monkeypatch.setattr(diagnosis_module, "held_out_score", lambda *a: worse_reset)
    monkeypatch.setattr(fits, "stage", lambda name, jobs: pytest.fail("fitted again without cause"))
    assert fits._from_config([([effect], {})], [drifted]) == [drifted]
