"""``kind: effect``: a fault script switches on an effect of the rig's library (the gap diagnosis's
forms and parameters) and ramps it; bad entries fail at load with the file, entry and key; an
acceptance plan attaches the effects its steps ramp."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil_plant.cli import main
from hil_plant.config import load_config, resolve_config
from hil_plant.errors import ConfigError
from hil_plant.faults import parse_fault_script

DEAD_BAND = {
    "kind": "effect",
    "target": "valve_dead_band",
    "set": {"gap_dead_band_mA": 1.5},
    "at_s": 0.5,
    "ramp_s": 0.5,
}


def _script(tmp_path: Path, entry: dict[str, object]) -> Path:
    import yaml

    path = tmp_path / "faults.yaml"
    path.write_text(yaml.safe_dump({"faults": [entry]}))
    return path


def test_the_script_attaches_the_effect_and_the_run_uses_it() -> None:
    config = load_config(resolve_config("hst"))
    injector = parse_fault_script({"faults": [DEAD_BAND]}, config, "inline")
    assert injector.config.effects == ("valve_dead_band",)
    assert "gap_dead_band_mA" in injector.config.model.params_type.field_names()
    assert injector.config.rig.name == "hst"
    assert config.effects == ()  # the config given is left as it was


def test_simulate_ramps_the_dead_band_in_and_the_speed_falls(tmp_path: Path) -> None:
    out = tmp_path / "run.csv"
    args = ["simulate", "hst", "--set", "valve_current_mA=2", "--duration", "1.5", "--out", str(out)]
    assert main([*args, "--faults", str(_script(tmp_path, DEAD_BAND)), "--json"]) == 0
    faulted = np.genfromtxt(out, delimiter=",", names=True)
    assert main([*args, "--json"]) == 0
    clean = np.genfromtxt(out, delimiter=",", names=True)
    np.testing.assert_array_equal(faulted["speed_rad_s"][:500], clean["speed_rad_s"][:500])
    # a 1.5 mA lap of a 2 mA command leaves a quarter of the opening: the speed falls to about a
    # quarter (24 -> 6 rad/s at this load)
    assert faulted["speed_rad_s"][-1] < 0.35 * clean["speed_rad_s"][-1]


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ({**DEAD_BAND, "target": "valve_lap"}, "rig hst carries no effect 'valve_lap'"),
        ({**DEAD_BAND, "set": {"gap_dead_band_mA": 99.0}}, "gap_dead_band_mA"),
        ({**DEAD_BAND, "set": {"gap_dead_band_mm": 1.0}}, "gap_dead_band_mm"),
        ({**DEAD_BAND, "set": {}}, "give the effect's parameters to change"),
    ],
)
def test_bad_effect_entries_fail_at_load(tmp_path: Path, entry: dict[str, object], message: str) -> None:
    config = load_config(resolve_config("hst"))
    with pytest.raises(ConfigError, match=message):
        parse_fault_script({"faults": [entry]}, config, str(tmp_path / "faults.yaml"))


def test_an_effect_the_rig_does_not_carry_is_refused_with_those_it_carries() -> None:
    config = load_config(resolve_config("mts_press"))
    carried = (
        r"inline: faults\[0\]: target: rig mts_press carries no effect 'valve_dead_band' "
        r"\(it carries: friction_stiction, load_friction, valve_dynamics\)"
    )
    with pytest.raises(ConfigError, match=carried):
        parse_fault_script({"faults": [DEAD_BAND]}, config, "inline")
    # a misspelt effect gets the closest the rig carries
    misspelt = {**DEAD_BAND, "target": "load_frictin"}
    with pytest.raises(ConfigError, match=r"faults\[0\]: target: .*\(did you mean `load_friction`\?\)"):
        parse_fault_script({"faults": [misspelt]}, config, "inline")


def test_a_rig_without_an_effect_library_says_so() -> None:
    import dataclasses

    config = load_config(resolve_config("mts_press"))
    bare = dataclasses.replace(config, rig=dataclasses.replace(config.rig, effects=None))
    with pytest.raises(ConfigError, match="rig mts_press carries no effects that can be attached"):
        parse_fault_script({"faults": [DEAD_BAND]}, bare, "inline")


def test_an_acceptance_plan_attaches_the_effects_its_steps_ramp(tmp_path: Path) -> None:
    from hil_plant.acceptance.plan import parse_plan

    step = {"name": "lap grows", "duration_s": 1.0, "faults": {"faults": [{**DEAD_BAND, "at_s": 0.1}]}}
    plan = {"config": "hst", "initial": {"setpoint": 40.0}, "steps": [step]}
    attached = parse_plan({**plan, "effects": ["valve_dead_band"]}, str(tmp_path / "plan.yaml"))
    assert attached.config.effects == ("valve_dead_band",)
    with pytest.raises(ConfigError, match="rig hst carries no effect 'valve_lap'"):
        parse_plan({**plan, "effects": ["valve_lap"]}, str(tmp_path / "plan.yaml"))
