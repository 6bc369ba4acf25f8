"""Plant faults change exactly their parameter at run time (``on_params``), ramp in, compose in
script order, never hand the loop an unsound set, and act on the running plant without a restart."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
from test_faults_support import HandFrame, drive, injector, plant_config, run_loop

from hil_plant.errors import ConfigError
from hil_plant.faults import get_kind
from hil_plant.faults.plant import ParamChange
from hil_plant.models.base import ModelParams

WINDOW = {"at_s": 0.02, "duration_s": 0.02}  # frames 20..39


def run(*entries: dict[str, Any], plant: str = "hst", frames: int = 60) -> list[HandFrame]:
    return drive(injector(*entries, plant=plant), frames, plant=plant)


def value_of(params: ModelParams | None, name: str) -> float:
    """One parameter of a set the hooks returned (None would be a bug here)."""
    assert params is not None
    return float(getattr(params, name))


def only_changed(params: ModelParams | None, base: ModelParams, name: str) -> float:
    """The value of ``name`` in ``params``, after checking that nothing else differs from ``base``."""
    assert params is not None
    assert dataclasses.replace(params, **{name: getattr(base, name)}) == base
    return float(getattr(params, name))


@pytest.mark.parametrize(
    ("plant", "entry", "effect_param", "expected"),
    [
        (
            "hst",
            {"kind": "leakage", "target": "Ripl_Nsm5", "leakage_factor": 4.0},
            "gap_cross_leak_factor",
            4.0,
        ),
        (
            "hst",
            {"kind": "leakage", "target": "Rlkg_Nsm5", "added_conductance_m3_s_Pa": 1.0e-12},
            "gap_external_leak_factor",
            1.0 + 1.0e-12 * 1.5e12,  # 1 / R + g, as a factor on 1 / R
        ),
        (
            "cylinder",
            {"kind": "leakage", "target": "K1_m3_s_Pa", "added_conductance_m3_s_Pa": 2.0e-12},
            "gap_cross_leak_m3_s_Pa",
            2.0e-12,
        ),
        (
            "cylinder",
            {"kind": "leakage", "target": "valve_null_leak_m3_s_Pa", "leakage_factor": 3.0},
            "gap_null_leak_factor",
            3.0,
        ),
    ],
)
def test_a_leakage_fault_is_the_rigs_leakage_effect_its_constant_untouched(
    plant: str, entry: dict[str, Any], effect_param: str, expected: float
) -> None:
    # one form of the physics: the fault attaches the library's leakage_change and moves its
    # factor (or added conductance), the same law the gap diagnosis fits; the rig's own constant
    # stays as the config has it
    hooks = injector({**entry, **WINDOW}, plant=plant)
    assert hooks.config.effects == ("leakage_change",)
    base = hooks.config.params
    result = drive(hooks, 60, plant=plant)
    assert all(frame.params is base for frame in result[:20])
    for frame in result[20:40]:
        assert only_changed(frame.params, base, effect_param) == pytest.approx(expected, rel=1e-12)
        assert value_of(frame.params, entry["target"]) == getattr(plant_config(plant).params, entry["target"])
    assert all(frame.params is base for frame in result[40:])


@pytest.mark.parametrize(
    ("plant", "entry", "expected"),
    [
        ("hst", {"kind": "supply_drop", "target": "Psupl_Pa", "factor": 0.5}, 50.0e5),
        ("hst", {"kind": "supply_drop", "target": "Psupl_Pa", "offset": -20.0e5}, 80.0e5),
        ("cylinder", {"kind": "supply_drop", "target": "pump_flow_m3_s", "factor": 0.5}, 0.5 * 3.8 / 60000.0),
        ("cylinder", {"kind": "supply_drop", "target": "relief_crack_Pa", "value": 30.0e5}, 30.0e5),
        ("hst", {"kind": "air_in_oil", "target": "Kpm_Nm5", "factor": 0.1}, 1.0e13),
        ("cylinder", {"kind": "air_in_oil", "target": "bulk_modulus_Pa", "factor": 0.2}, 0.3e9),
        ("hst", {"kind": "friction", "target": "Tst_Nm", "factor": 3.0}, 7.5),
        ("cylinder", {"kind": "friction", "target": "viscous_Ns_m", "offset": 50.0}, 200.0),
        ("hst", {"kind": "load_change", "target": "J_kgm2", "value": 0.003}, 0.003),
        ("hst", {"kind": "param", "target": "Dm_m3_rad", "factor": 0.9}, 0.9 * 1.68e-6),
    ],
)
def test_each_plant_kind_changes_only_its_parameter_while_active(
    plant: str, entry: dict[str, Any], expected: float
) -> None:
    result = run({**entry, **WINDOW}, plant=plant)
    base = plant_config(plant).params
    assert all(frame.params is base for frame in result[:20])
    for frame in result[20:40]:
        assert only_changed(frame.params, base, entry["target"]) == pytest.approx(expected, rel=1e-12)
    assert all(frame.params is base for frame in result[40:])
    # A constant fault hands the loop one object: it applies it once, not every frame.
    assert len({id(frame.params) for frame in result[20:40]}) == 1


def test_load_change_on_the_cylinder_mass_acts_on_the_command() -> None:
    result = drive(
        injector(
            {"kind": "load_change", "target": "load_mass_kg", "factor": 10.0, **WINDOW}, plant="cylinder"
        ),
        60,
        plant="cylinder",
        commands=lambda k: {
            "valve_cmd_pct": 1.0,
            "load_mass_kg": 2.0,
            "load_force_N": 0.0,
            "position_setpoint_mm": 100.0,
        },
    )
    masses = [frame.commands["load_mass_kg"] for frame in result]
    assert masses == [2.0] * 20 + [20.0] * 20 + [2.0] * 20
    assert all(frame.commands["valve_cmd_pct"] == 1.0 for frame in result)
    assert all(frame.params is plant_config("cylinder").params for frame in result)


def test_leakage_ramps_linearly_in_conductance() -> None:
    result = run(
        {"kind": "leakage", "target": "Ripl_Nsm5", "leakage_factor": 11.0, "at_s": 0.01, "ramp_s": 0.01}
    )
    # the leakage effect's factor on the rig's 1 / Ripl: the cross-port conductance the form sees
    conductance = np.array(
        [
            value_of(frame.params, "gap_cross_leak_factor") / value_of(frame.params, "Ripl_Nsm5")
            for frame in result[10:25]
        ]
    )
    g0 = 1.0 / 3.2e12
    expected = g0 * (1.0 + 10.0 * np.minimum(np.arange(15) / 10.0, 1.0))
    np.testing.assert_allclose(conductance, expected, rtol=1e-12)
    # A new set each frame of the ramp, then one object.
    assert len({id(frame.params) for frame in result[10:21]}) == 11
    assert len({id(frame.params) for frame in result[20:]}) == 1


def test_entries_on_one_parameter_compose_in_script_order() -> None:
    result = run(
        {"kind": "supply_drop", "target": "Psupl_Pa", "factor": 0.5, "at_s": 0.01},
        {"kind": "supply_drop", "target": "Psupl_Pa", "offset": -10.0e5, "at_s": 0.02},
        {"kind": "friction", "target": "Tst_Nm", "factor": 2.0, "at_s": 0.03},
    )
    supply = [value_of(frame.params, "Psupl_Pa") for frame in result]
    assert supply[5] == 100.0e5 and supply[15] == 50.0e5 and supply[25] == 40.0e5
    last = result[35].params
    assert last is not None and value_of(last, "Tst_Nm") == 5.0 and value_of(last, "Psupl_Pa") == 40.0e5


def test_a_combination_that_breaks_the_parameters_keeps_the_last_sound_set() -> None:
    hooks = injector(
        {"kind": "supply_drop", "target": "Psupl_Pa", "value": 15.0e5, "at_s": 0.01},
        {"id": "too_far", "kind": "supply_drop", "target": "Psupl_Pa", "offset": -10.0e5, "at_s": 0.02},
    )
    result = drive(hooks, 30)
    sound = result[15].params
    assert sound is not None and value_of(sound, "Psupl_Pa") == 15.0e5
    # 5 bar is below the 10 bar boost pressure: refused, the 15 bar set stays in force.
    assert all(frame.params is sound for frame in result[20:])
    assert hooks.errors == 10
    errors = [event for event in hooks.events() if event["event"] == "error"]
    assert errors and "supply 500000 Pa must be above boost" in errors[0]["reason"]


def test_relief_drift_walks_at_its_rate_and_stops_at_its_limit() -> None:
    result = run(
        {
            "kind": "relief_drift",
            "target": "relief_crack_Pa",
            "rate_Pa_s": -1.0e7,
            "max_change_Pa": 1.0e5,
            "at_s": 0.0,
        },
        plant="cylinder",
        frames=30,
    )
    crack = np.array([value_of(frame.params, "relief_crack_Pa") for frame in result])
    np.testing.assert_allclose(crack[:11], 57.0e5 - 1.0e7 * np.arange(11) * 1e-3, rtol=1e-12)
    assert np.all(crack[10:] == 56.0e5)


def test_relief_drift_without_a_limit_stops_at_the_physical_bound() -> None:
    result = run(
        {"kind": "relief_drift", "target": "load_valve_crack_Pa", "rate_Pa_s": -1.0e9, "at_s": 0.0}, frames=5
    )
    assert [value_of(frame.params, "load_valve_crack_Pa") for frame in result] == [
        5.0e5,
        0.0,
        0.0,
        0.0,
        0.0,
    ]


# ---------------------------------------------------------------------------------- in the loop


def test_in_the_loop_a_leak_slows_the_motor_without_a_restart_and_goes_away_at_its_end() -> None:
    entry = {"kind": "leakage", "target": "Rlkg_Nsm5", "leakage_factor": 50.0, "at_s": 0.2, "duration_s": 0.4}
    clean = run_loop(None, 1.0, controller=False)
    hooks = injector(entry)
    faulted = run_loop(hooks, 1.0, controller=False)
    speed_clean = np.array(clean.column("readings_in", "speed_rad_s"))
    speed = np.array(faulted.column("readings_in", "speed_rad_s"))
    # The same state up to the fault (the readings sent in frame k are the state at k + 1).
    np.testing.assert_array_equal(speed[:200], speed_clean[:200])
    assert speed[200] != speed_clean[200]
    assert speed[599] < speed_clean[599] - 5.0  # external leak: less flow through the motor
    assert abs(speed[-1] - speed_clean[-1]) < 0.5  # back once the leak is gone
    loop = faulted.rig.loop
    # the loop runs the rig with the leakage effect attached (the fault's form), at the config's
    # values outside the fault, its external factor at 50 inside, the rig's Rlkg untouched
    assert loop.solver.params is hooks.config.params
    applied = [frame.params for frame in faulted.frames]
    assert all(params is hooks.config.params for params in applied[:200] + applied[600:])
    assert all(
        value_of(params, "gap_external_leak_factor") == pytest.approx(50.0) for params in applied[200:600]
    )
    assert all(value_of(params, "Rlkg_Nsm5") == 1.5e12 for params in applied[200:600])


def test_a_bench_reset_restores_the_config_and_the_fault_applies_again_at_once() -> None:
    entry = {"kind": "friction", "target": "Tst_Nm", "factor": 2.0, "at_s": 0.0}
    run = run_loop(injector(entry), 0.1, bench=[(0.05, "PlantControl", {"bench_command": 3})])
    assert run.summary["bench"]["resets"] == 1
    assert any(event["event"] == "reset" for event in run.events())
    # The loop applies the config's set while it decodes the reset; the hooks that follow in the
    # same frame hand it the fault's set again, so no step runs without the fault.
    assert value_of(run.rig.loop.solver.params, "Tst_Nm") == 5.0
    assert all(value_of(frame.params, "Tst_Nm") == 5.0 for frame in run.frames)


@pytest.mark.parametrize(
    ("plant", "kind", "target", "change", "not_its_target"),
    [
        ("hst", "supply_drop", "Psupl_Pa", {"factor": 0.5}, "Tst_Nm"),
        ("hst", "air_in_oil", "Kpp_Nm5", {"value": 3.0e13}, "Psupl_Pa"),
        ("hst", "friction", "Rl_Nms_rad", {"offset": 0.02}, "Kpm_Nm5"),
        ("cylinder", "supply_drop", "relief_crack_Pa", {"value": 30.0e5}, "coulomb_N"),
        ("cylinder", "air_in_oil", "bulk_modulus_Pa", {"factor": 0.2}, "pump_flow_m3_s"),
        ("mts_press", "friction", "damping_Ns_m", {"factor": 3.0}, "loop_gain_1_s"),
    ],
)
def test_a_named_kind_on_a_rig_constant_is_the_parameter_change_on_the_rigs_targets_only(
    plant: str, kind: str, target: str, change: dict[str, float], not_its_target: str
) -> None:
    kind_class = get_kind(kind)
    assert issubclass(kind_class, ParamChange) and kind == kind_class.NAME
    ramp = {"at_s": 0.01, "ramp_s": 0.01, "duration_s": 0.02}
    named = run({"kind": kind, "target": target, **change, **ramp}, plant=plant, frames=40)
    generic = run({"kind": "param", "target": target, **change, **ramp}, plant=plant, frames=40)
    assert [frame.params for frame in named] == [frame.params for frame in generic]
    assert any(frame.params is not None and frame.params != plant_config(plant).params for frame in named)
    with pytest.raises(ConfigError) as err:
        injector({"kind": kind, "target": not_its_target, **change, "at_s": 0.0}, plant=plant)
    assert (
        f"faults[0]: target: '{not_its_target}' is not a parameter this kind can change on plant {plant}"
        in str(err.value)
    )
