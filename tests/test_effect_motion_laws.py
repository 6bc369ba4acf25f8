"""The command and motion effects' families (``valve_dead_band``, ``friction_stiction`` and the other
effects of the drive's command and motion): each at its null is the bare rig bit for bit, and each
new member does what its law says, its parameter recovered from a short simulated run."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
import scipy.optimize

from hil_plant.effects.friction_stiction import stribeck_excess
from hil_plant.models.base import ModelParams, PlantModel
from hil_plant.models.valve import OPENING_LAW_LINEAR_BELOW, dead_band, lap, opening_law
from hil_plant.rigs.cylinder import effects as cylinder_effects
from hil_plant.rigs.cylinder.equations import CYLINDER
from hil_plant.rigs.hst import effects as hst_effects
from hil_plant.rigs.hst.equations import HST
from hil_plant.rigs.mts_press import effects as press_effects
from hil_plant.rigs.mts_press.equations import MTS_PRESS
from hil_plant.solver.simulate import Solver, steady_state

DT_S = 1.0e-3

#: the effects of the drive's command and motion each rig carries
FAMILIES: dict[str, tuple[str, ...]] = {
    "hst": (
        "valve_dead_band",
        "friction_stiction",
        "valve_dynamics",
        "bulk_modulus",
        "piston_ripple",
        "drive_current_noise",
    ),
    "cylinder": (
        "valve_dead_band",
        "friction_stiction",
        "valve_dynamics",
        "bulk_modulus",
        "drive_current_noise",
    ),
    "mts_press": ("friction_stiction", "valve_dynamics"),
}
RIGS: dict[str, tuple[PlantModel, Any]] = {
    "hst": (HST, hst_effects),
    "cylinder": (CYLINDER, cylinder_effects),
    "mts_press": (MTS_PRESS, press_effects),
}


def _inputs(model: PlantModel, rig: str, n: int, command: np.ndarray | None = None) -> np.ndarray:
    """Inputs at their defaults with a varied command: steps through zero and a sweep."""
    t = np.arange(n) * DT_S
    u = np.tile(np.asarray(model.input_defaults, dtype=np.float64), (n, 1))
    if command is None:
        if rig == "hst":
            command = 4.0 + 6.0 * (t > 0.1) - 14.0 * (t > 0.25) + 3.0 * np.sin(2 * np.pi * 9.0 * t)
        elif rig == "cylinder":
            command = 40.0 * np.sign(np.sin(2 * np.pi * 5.0 * t)) + 8.0 * np.sin(2 * np.pi * 23.0 * t)
        else:
            command = 4.0 * np.sin(2 * np.pi * (1.0 + 6.0 * t) * t)
    u[:, 0] = command
    if rig == "hst":
        u[:, 1] = 5e9
    elif rig == "cylinder":
        u[:, model.input_names.index("load_mass_kg")] = 10.0
    if "ref_time_s" in model.input_names:
        u[:, model.input_names.index("ref_time_s")] = t
    return u


def _readings(model: PlantModel, params: ModelParams, u: np.ndarray, substeps: int = 2) -> np.ndarray:
    x0 = steady_state(model, params, u[0], frame_s=DT_S, substeps=substeps)
    _, readings, done = Solver(model, params, DT_S, substeps).run(x0, u)
    assert done == u.shape[0]
    return readings[:done]


@pytest.mark.parametrize(("rig", "effect_id"), [(r, e) for r, ids in FAMILIES.items() for e in ids])
def test_a_family_at_its_null_is_the_bare_rig_bit_for_bit(rig: str, effect_id: str) -> None:
    bare, module = RIGS[rig]
    composed = module.attach((effect_id,)).model
    n = 400
    reference = _readings(bare, bare.params_type(), _inputs(bare, rig, n))
    # every member's parameters at their null, the composed model's defaults
    nulls = composed.params_type()
    attachment = next(a for a in module.ATTACHMENTS if a.effect_id == effect_id)
    for declared in attachment.params:
        assert getattr(nulls, declared.name) == declared.null
    found = _readings(composed, nulls, _inputs(composed, rig, n))
    assert np.array_equal(found, reference)


def test_every_rig_library_still_lists_the_families() -> None:
    for rig, ids in FAMILIES.items():
        assert set(ids) <= {a.effect_id for a in RIGS[rig][1].ATTACHMENTS}


# ---- the valve's opening law and its asymmetric lap ----------------------------------------------


def test_the_opening_law_is_a_power_of_the_travel_odd_and_monotone() -> None:
    full = 15.0
    assert opening_law(7.5, full, 2.0) == pytest.approx(15.0 * 0.25)
    assert opening_law(-7.5, full, 2.0) == pytest.approx(-15.0 * 0.25)
    assert opening_law(3.0, full, 0.7) == pytest.approx(15.0 * 0.2**0.7)
    assert opening_law(full, full, 1.7) == pytest.approx(full)
    assert opening_law(4.2, full, 1.0) == 4.2
    x = np.linspace(-20.0, 20.0, 4001)
    for gamma in (0.6, 1.3, 2.0):
        y = np.array([opening_law(v, full, gamma) for v in x])
        assert np.all(np.diff(y) > 0.0)
        # continuous where the law is continued linearly towards null
        edge = OPENING_LAW_LINEAR_BELOW * full
        assert opening_law(edge * (1 - 1e-9), full, gamma) == pytest.approx(opening_law(edge, full, gamma))


def test_an_asymmetric_lap_shuts_each_side_at_its_own_width() -> None:
    assert lap(2.0, 1.5, 0.5) == pytest.approx(0.5)
    assert lap(1.4, 1.5, 0.5) == 0.0
    assert lap(-0.4, 1.5, 0.5) == 0.0
    assert lap(-2.0, 1.5, 0.5) == pytest.approx(-1.5)
    for x in (-3.0, -0.7, 0.0, 0.2, 2.9):
        assert lap(x, 0.8, 0.8) == dead_band(x, 0.8)


HST_GAP = hst_effects.attach(("valve_dead_band",)).model
SPEED = HST.output_names.index("speed_rad_s")


def _with(model: PlantModel, **changes: float) -> ModelParams:
    """The composed model's parameters, its effects at their null, with ``changes``."""
    params: Any = model.params_type()
    found: ModelParams = dataclasses.replace(params, **changes)
    return found


def _hst_speed(command_mA: float, **changes: float) -> float:
    n = 500
    params = _with(HST_GAP, **changes)
    u = _inputs(HST_GAP, "hst", n, np.full(n, command_mA))
    return float(_readings(HST_GAP, params, u)[-1, SPEED])


@pytest.mark.parametrize("gamma", [0.7, 1.6])
def test_an_opening_law_opens_the_hst_valve_as_its_power_of_the_current(gamma: float) -> None:
    # the spool settles at the command; the edges see 15 mA (8 / 15)^gamma, so the rig turns as
    # the bare valve does at that opening
    seen_mA = 15.0 * (8.0 / 15.0) ** gamma
    assert _hst_speed(8.0, gap_opening_exponent=gamma) == pytest.approx(_hst_speed(seen_mA), rel=1e-4)


def test_a_skewed_lap_takes_its_own_width_off_each_direction_of_the_hst_valve() -> None:
    width, skew = 1.0, 0.5
    lapped = {"gap_dead_band_mA": width, "gap_dead_band_skew": skew}
    assert _hst_speed(8.0, **lapped) == pytest.approx(_hst_speed(8.0 - 1.5), rel=1e-4)
    assert _hst_speed(-8.0, **lapped) == pytest.approx(_hst_speed(-8.0 + 0.5), rel=1e-4)


def test_an_opening_law_opens_the_cylinder_valve_as_its_power_of_the_command() -> None:
    model = cylinder_effects.attach(("valve_dead_band",)).model
    velocity = CYLINDER.output_names.index("velocity_mm_s")
    n = 150

    def steady(command_pct: float, **changes: float) -> float:
        params = _with(model, **changes)
        return float(
            _readings(model, params, _inputs(model, "cylinder", n, np.full(n, command_pct)))[-1, velocity]
        )

    gamma = 1.4
    assert steady(30.0, gap_opening_exponent=gamma) == pytest.approx(steady(100.0 * 0.3**gamma), rel=1e-3)


def _recovered(simulate: Any, truth: float, low: float, high: float) -> float:
    """The value of one parameter that fits ``simulate(value)`` to ``simulate(truth)`` best."""
    measured = simulate(truth)

    def cost(log_value: float) -> float:
        error = simulate(math.exp(log_value)) - measured
        return float(error @ error)

    found = scipy.optimize.minimize_scalar(
        cost, bounds=(math.log(low), math.log(high)), method="bounded", options={"xatol": 1e-3}
    )
    return math.exp(float(found.x))


def test_the_opening_exponent_is_recovered_from_a_short_hst_run() -> None:
    n = 600
    t = np.arange(n) * DT_S
    command = 3.0 + 5.0 * (t > 0.2) + 4.0 * (t > 0.4)

    def speeds(gamma: float) -> np.ndarray:
        params = _with(HST_GAP, gap_opening_exponent=gamma)
        return _readings(HST_GAP, params, _inputs(HST_GAP, "hst", n, command))[:, SPEED]

    assert _recovered(speeds, 1.35, 0.6, 2.0) == pytest.approx(1.35, rel=0.02)


# ---- the Stribeck curve's exponent ----------------------------------------------------------------


def test_the_stribeck_curve_falls_with_its_exponent() -> None:
    excess, v_s, v_reg = 3.0, 2.0, 0.05
    # the Gaussian curve of the bare form, bit for bit
    for w in (-3.0, -0.1, 0.3, 2.0, 5.0):
        gaussian = excess * math.exp(-(w / v_s) * (w / v_s)) * math.tanh(w / v_reg)
        assert stribeck_excess(w, excess, v_s, v_reg) == gaussian
        assert stribeck_excess(w, excess, v_s, v_reg, 2.0) == gaussian
    # at the Stribeck speed every curve is down to 1/e; below it a smaller exponent falls faster
    for delta in (0.5, 1.0, 1.5):
        assert stribeck_excess(v_s, excess, v_s, v_reg, delta) == pytest.approx(excess * math.exp(-1.0))
        assert stribeck_excess(-v_s, excess, v_s, v_reg, delta) == pytest.approx(-excess * math.exp(-1.0))
        assert stribeck_excess(0.5 * v_s, excess, v_s, v_reg, delta) < stribeck_excess(
            0.5 * v_s, excess, v_s, v_reg
        )
        assert stribeck_excess(3.0 * v_s, excess, v_s, v_reg, delta) > stribeck_excess(
            3.0 * v_s, excess, v_s, v_reg
        )


def test_the_stribeck_exponent_is_recovered_from_a_short_hst_run() -> None:
    model = hst_effects.attach(("friction_stiction",)).model
    n = 800
    t = np.arange(n) * DT_S
    # a slow sweep of the speed through the Stribeck region, both ways
    command = 1.2 * np.sin(2.0 * np.pi * 1.25 * t)

    def speeds(delta: float) -> np.ndarray:
        params = _with(
            model,
            gap_stiction_excess_Nm=3.0,
            gap_stribeck_speed_rad_s=2.0,
            gap_stribeck_exponent=delta,
        )
        return _readings(model, params, _inputs(model, "hst", n, command))[:, SPEED]

    assert np.max(np.abs(speeds(1.0) - speeds(2.0))) > 0.2  # the exponent shows in the speed
    assert _recovered(speeds, 1.0, 0.5, 2.5) == pytest.approx(1.0, rel=0.03)
