"""The gap plants: each rig's diagnosis set-up lives in its own package and is built by the public
``library_plant``; the effects a rig does not carry are derived from what it attaches; the inputs a
log feeds are the rig's declaration, and the generic code names no rig's signals."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hil_plant.effects import get_effect
from hil_plant.errors import ConfigError
from hil_plant.gap.data import MeasuredRun
from hil_plant.gap.effects import EFFECT_IDS, OUTPUT_EFFECTS
from hil_plant.gap.evaluate import Evaluator
from hil_plant.gap.plants import NOT_ATTACHED, gap_plant, library_plant, not_applicable
from hil_plant.rigs import RIGS, get_rig
from hil_plant.rigs.hst.effects import library as hst_library
from hil_plant.rigs.hst.equations import HstParams
from hil_plant.rigs.mts_press.effects import library as press_library

ROOT = Path(__file__).resolve().parent.parent
#: the suspects of the library a rig may lack: neither a readings effect nor a rig element
PLANT_EFFECTS = [e for e in EFFECT_IDS if e not in OUTPUT_EFFECTS and get_effect(e).suspect]


@pytest.mark.parametrize("name", sorted(RIGS))
def test_a_shipped_rig_s_diagnosis_set_up_lives_in_its_own_package(name: str) -> None:
    spec = get_rig(name).diagnosis
    assert spec is not None
    assert spec.library == f"hil_plant.rigs.{name}.gap:library"
    plant = gap_plant(name)
    # every plant effect of the library is either carried or listed as not applicable, never both
    assert set(plant.not_applicable) == set(PLANT_EFFECTS) - set(plant.effects)
    assert all(reason for reason in plant.not_applicable.values())


def test_what_a_rig_does_not_attach_is_not_applicable_with_its_reason_or_the_default() -> None:
    found = not_applicable("demo", ["valve_dynamics"], {"piston_ripple": "a vane actuator, no pistons"})
    assert set(found) == set(PLANT_EFFECTS) - {"valve_dynamics"}
    # the reasons given first, in the rig's order; every other one in the library's order
    assert next(iter(found)) == "piston_ripple" and found["piston_ripple"] == "a vane actuator, no pistons"
    rest = [effect_id for effect_id in found if effect_id != "piston_ripple"]
    assert rest == [e for e in PLANT_EFFECTS if e not in ("piston_ripple", "valve_dynamics")]
    assert {found[effect_id] for effect_id in rest} == {NOT_ATTACHED}
    assert "sensor_delay" not in found  # the diagnosis adds the output effects to every rig


@pytest.mark.parametrize(
    ("reasons", "message"),
    [
        (
            {"valve_dynamics": "no valve"},
            "a reason is given why 'valve_dynamics' does not apply, but it attaches",
        ),
        ({"sensor_delay": "no sensor"}, "'sensor_delay', which is not a plant effect of the library"),
        ({"valve_deadband": "typo"}, "'valve_deadband', which is not a plant effect of the library"),
    ],
)
def test_a_reason_for_an_attached_or_unknown_effect_is_an_error(
    reasons: dict[str, str], message: str
) -> None:
    with pytest.raises(ConfigError, match=f"rig demo: diagnosis: .*{message}"):
        not_applicable("demo", ["valve_dynamics"], reasons)


def test_a_reference_input_is_an_input_of_the_model_fed_from_a_reading_or_the_run_s_time() -> None:
    rig = get_rig("hst")
    assert rig.diagnosis is not None
    with pytest.raises(ConfigError, match="rig hst: diagnosis: reference input 'ref_angle' is not an input"):
        library_plant(rig, rig.diagnosis, hst_library(), reference_inputs=(("ref_angle", "angle_rad"),))
    with pytest.raises(ConfigError, match="'ref_angle_rad' is fed from 'shaft_angle', neither a reading"):
        library_plant(rig, rig.diagnosis, hst_library(), reference_inputs=(("ref_angle_rad", "shaft_angle"),))


def test_parameters_coupled_to_an_effect_the_rig_does_not_carry_are_an_error() -> None:
    rig = get_rig("mts_press")
    assert rig.diagnosis is not None
    coupling = gap_plant("mts_press").effects["load_friction"].params[-1]
    assert coupling.name == "velocity_stiffness_Ns_m"
    with pytest.raises(ConfigError, match="coupled to 'piston_ripple', which it does not carry"):
        library_plant(rig, rig.diagnosis, press_library(), coupled_params={"piston_ripple": (coupling,)})


def _hst_run(readings: dict[str, np.ndarray], n: int = 20) -> MeasuredRun:
    inputs = {"valve_current_mA": np.full(n, 5.0), "load_resistance_Nsm5": np.full(n, 5e9)}
    # a log that does not start at zero: the ripple's clock counts from its first sample
    return MeasuredRun("log", 12.5 + np.arange(n, dtype=np.float64) * 1e-3, inputs, readings)


def test_the_hst_ripple_s_reference_inputs_are_fed_as_the_rig_declares() -> None:
    n = 20
    angle = np.linspace(3.0, 3.2, n)
    speed = np.full(n, 10.0)
    run = _hst_run({"angle_rad": angle, "speed_rad_s": speed}, n)
    plant = gap_plant("hst")
    column = plant.model.input_names.index
    fed = Evaluator(plant, HstParams(), [run], ["speed_rad_s"]).inputs[0]
    np.testing.assert_array_equal(fed[:, column("ref_angle_rad")], angle)
    np.testing.assert_array_equal(fed[:, column("ref_speed_rad_s")], speed)
    np.testing.assert_array_equal(fed[:, column("ref_time_s")], run.time_s - run.time_s[0])
    # a run that does not log the angle holds its input at the default
    unlogged = Evaluator(plant, HstParams(), [_hst_run({"speed_rad_s": speed}, n)], ["speed_rad_s"]).inputs[0]
    np.testing.assert_array_equal(unlogged[:, column("ref_angle_rad")], np.zeros(n))
    # the declaration, not the input's name, feeds it: a plant that declares none holds them all
    bare = Evaluator(dataclasses.replace(plant, reference_inputs=()), HstParams(), [run], ["speed_rad_s"])
    for name in ("ref_angle_rad", "ref_speed_rad_s", "ref_time_s"):
        np.testing.assert_array_equal(bare.inputs[0][:, column(name)], np.zeros(n))


def _string_literals(path: Path) -> set[str]:
    """The string constants of a module that are not docstrings."""
    tree = ast.parse(path.read_text())
    docstrings = {
        id(node.body[0].value)
        for node in ast.walk(tree)
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef))
        and node.body
        and isinstance(node.body[0], ast.Expr)
        and isinstance(node.body[0].value, ast.Constant)
    }
    return {
        node.value
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings
    }


@pytest.mark.parametrize("module", ["evaluate.py", "plants.py"])
def test_the_generic_gap_code_names_no_rig_s_signals(module: str) -> None:
    signals: set[str] = set()
    for name in RIGS:
        model = gap_plant(name).model
        signals.update(model.input_names, model.output_names)
    named = _string_literals(ROOT / "hil_plant" / "gap" / module) & (signals | set(RIGS))
    assert not named, f"hil_plant/gap/{module} names {sorted(named)}: declare them in the rig's package"


@pytest.mark.parametrize(
    "library", ["hil_plant.rigs.mts_press.gap:no_such_set_up", "no_such_rig_package.gap:library"]
)
def test_a_set_up_that_cannot_be_loaded_is_a_config_error_naming_the_rig(
    library: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    import hil_plant.gap.plants as plants

    press = get_rig("mts_press")
    assert press.diagnosis is not None
    broken = dataclasses.replace(
        press, name="broken_press", diagnosis=dataclasses.replace(press.diagnosis, library=library)
    )
    monkeypatch.setattr(plants, "get_rig", lambda name: broken)
    with pytest.raises(
        ConfigError, match=f"rig broken_press: diagnosis: its set-up {library} cannot be loaded"
    ):
        plants.gap_plant("broken_press")
