"""Acceptance plans: the shipped ones load, and every mistake in a plan names its file, key path
and what is wrong (``hil-plant accept`` then exits with status 2)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from hil_plant.acceptance.plan import CRITERIA, load_plan, parse_plan
from hil_plant.acceptance.session import Ramp, Square, Step
from hil_plant.cli import main
from hil_plant.config import config_dir
from hil_plant.errors import ConfigError

PLANS = config_dir() / "acceptance"
SHIPPED = sorted(PLANS.glob("*.yaml"))


def minimal(**changes: Any) -> dict[str, Any]:
    plan: dict[str, Any] = {
        "config": "hst",
        "initial": {"setpoint": 50.0},
        "steps": [{"name": "up", "duration_s": 0.5, "setpoint": 60.0, "criteria": {"overshoot_pct": 5}}],
    }
    plan.update(changes)
    return plan


def parse(data: dict[str, Any]) -> Any:
    return parse_plan(data, "plans/p.yaml", PLANS)


def test_the_shipped_plans_load() -> None:
    names = {path.name for path in SHIPPED}
    assert {"hst_speed.yaml", "cylinder_position.yaml", "hst_faults.yaml"} <= names
    for path in SHIPPED:
        plan = load_plan(path)
        assert plan.steps and plan.criteria_count() > 0
    speed = load_plan(PLANS / "hst_speed.yaml")
    kinds = {type(step.setpoint) for step in speed.steps if step.setpoint is not None}
    assert {Step, Square, Ramp} <= kinds
    assert any(step.load for step in speed.steps)
    cylinder = load_plan(PLANS / "cylinder_position.yaml")
    masses = {step.load.get("load_mass_kg") for step in cylinder.steps if step.load}
    assert {10.0, 20.0} <= masses and cylinder.initial_load["load_mass_kg"] == 1.0
    faults = load_plan(PLANS / "hst_faults.yaml")
    assert all(step.faults is not None for step in faults.steps)


def test_every_criterion_kind_is_used_by_a_shipped_plan() -> None:
    used = {
        c.name for path in SHIPPED for plan in [load_plan(path)] for step in plan.steps for c in step.criteria
    }
    used |= {c.name for path in SHIPPED for c in load_plan(path).criteria}
    assert used == set(CRITERIA)


def test_criterion_shorthand_and_options() -> None:
    plan = parse(
        minimal(
            steps=[
                {
                    "duration_s": 1.0,
                    "setpoint": {"square": {"low": 40, "high": 60, "period_s": 0.5}},
                    "criteria": {
                        "rise_time_s": 0.1,
                        "settling_time_s": {"max": 0.3, "band_pct": 5},
                        "steady_state_error": {"max": 0.2, "window_s": 0.05},
                    },
                }
            ],
            criteria={"no_rx_timeout": True, "pressure_limit_bar": {"max": 99, "signals": ["p_pump_bar"]}},
        )
    )
    criteria = {c.name: c for c in plan.steps[0].criteria}
    assert criteria["rise_time_s"].limit == 0.1
    assert criteria["settling_time_s"].band_pct == 5.0
    assert criteria["steady_state_error"].window_s == 0.05
    assert {c.name for c in plan.criteria} == {"no_rx_timeout", "pressure_limit_bar"}
    assert plan.steps[0].name == "step 1"


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        ({"speed": 1}, "plans/p.yaml: speed: unknown key"),
        ({"initial": {}}, "plans/p.yaml: initial.setpoint: missing required key"),
        ({"initial": {"setpoint": 50, "load_mass_kg": 3}}, "plans/p.yaml: initial.load_mass_kg: unknown key"),
        ({"config": "nowhere.yaml"}, "nowhere.yaml: file not found"),
        ({"signal": "angle_rad"}, "plans/p.yaml: signal: no setpoint message commands 'angle_rad'"),
        ({"steps": []}, "plans/p.yaml: steps: must be a non-empty list of steps"),
        ({"steps": [{"setpoint": 60}]}, "plans/p.yaml: steps[0].duration_s: missing required key"),
        (
            {"steps": [{"duration_s": 1, "setpoint": {"chirp": 3}}]},
            "plans/p.yaml: steps[0].setpoint.chirp: unknown setpoint kind",
        ),
        (
            {"steps": [{"duration_s": 1, "setpoint": {"ramp": {"to": 3}}}]},
            "plans/p.yaml: steps[0].setpoint.ramp.over_s: missing required key",
        ),
        (
            {"steps": [{"duration_s": 1, "setpoint": {"sine": {"amplitude": 3}}}]},
            "plans/p.yaml: steps[0].setpoint.sine.period_s: missing required key",
        ),
        (
            {
                "steps": [
                    {
                        "duration_s": 1,
                        "setpoint": {"sine": {"amplitude": 3, "period_s": 0.5}},
                        "criteria": {"overshoot_pct": 5},
                    }
                ]
            },
            "plans/p.yaml: steps[0].criteria.overshoot_pct: needs a setpoint step or square wave",
        ),
        (
            {"steps": [{"duration_s": 1, "criteria": {"overshoot_pct": 5}}]},
            "plans/p.yaml: steps[0].criteria.overshoot_pct: needs a setpoint step or square wave",
        ),
        (
            {"steps": [{"duration_s": 1, "setpoint": 60, "criteria": {"recovery_time_s": 0.3}}]},
            "plans/p.yaml: steps[0].criteria.recovery_time_s: needs a load change or a fault",
        ),
        (
            {
                "steps": [
                    {
                        "duration_s": 1,
                        "setpoint": 60,
                        "criteria": {"settling_time_s": {"max": 1, "band_pct": 70}},
                    }
                ]
            },
            "plans/p.yaml: steps[0].criteria.settling_time_s.band_pct: 70 is outside [0.1, 50]",
        ),
        (
            {"steps": [{"duration_s": 1, "setpoint": 60, "criteria": {"rise_time": 0.1}}]},
            "plans/p.yaml: steps[0].criteria.rise_time: unknown criterion",
        ),
        (
            {"steps": [{"duration_s": 1, "load": {"load_resistance_Nsm5": -1}}]},
            "plans/p.yaml: steps[0].load.load_resistance_Nsm5: -1 is outside",
        ),
        (
            {
                "steps": [
                    {
                        "duration_s": 1,
                        "setpoint": 60,
                        "criteria": {"peak_pressure_bar": {"max": 9, "signals": ["p"]}},
                    }
                ]
            },
            "plans/p.yaml: steps[0].criteria.peak_pressure_bar.signals[0]: 'p' is not a reading",
        ),
        ({"criteria": {"overshoot_pct": 3}}, "plans/p.yaml: criteria.overshoot_pct: is judged on a step"),
    ],
)
def test_plan_errors_name_file_and_key_path(change: dict[str, Any], expected: str) -> None:
    with pytest.raises(ConfigError) as caught:
        parse(minimal(**change))
    assert str(caught.value).startswith(expected), str(caught.value)


def test_a_bad_inline_fault_script_names_the_plan_and_the_step() -> None:
    pytest.importorskip("hil_plant.faults.script")
    data = minimal(
        steps=[
            {"duration_s": 1, "faults": {"faults": [{"kind": "melt", "target": "speed_rad_s", "at_s": 0}]}}
        ]
    )
    with pytest.raises(ConfigError) as caught:
        parse(data)
    text = str(caught.value)
    assert text.startswith("plans/p.yaml: steps[0].faults: faults[0]"), text
    assert "melt" in text


def test_a_missing_fault_file_is_a_plan_error(tmp_path: Path) -> None:
    pytest.importorskip("hil_plant.faults.script")
    data = minimal(steps=[{"duration_s": 1, "faults": "no_such_script.yaml"}])
    with pytest.raises(ConfigError, match=r"no_such_script\.yaml: file not found"):
        parse_plan(data, str(tmp_path / "p.yaml"), tmp_path)


def test_cli_exits_2_on_a_bad_plan(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bad.yaml"
    data = minimal(steps=[{"duration_s": 1, "setpoint": 60, "criteria": {"settling_time_s": {"max": -1}}}])
    path.write_text(yaml.safe_dump(data))
    assert main(["accept", str(path), "--controller", "reference"]) == 2
    err = capsys.readouterr().err
    assert err.strip() == f"error: {path}: steps[0].criteria.settling_time_s.max: -1 is outside [0, inf]"


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--interface", "virtual"], "error: --interface: python-can's virtual bus reaches no other process"),
        ([], "error: --interface: give the bus of the external controller"),
        (
            ["--controller", "no_such_module:Thing"],
            "error: --controller: 'no_such_module:Thing': cannot import",
        ),
        (
            ["--controller", "hil_plant.controllers"],
            "error: --controller: 'hil_plant.controllers': expected module:object",
        ),
        (
            ["--controller", "reference", "--interface", "socketcan"],
            "error: --controller: an in-process controller",
        ),
    ],
)
def test_cli_argument_errors(args: list[str], expected: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["accept", str(PLANS / "hst_faults.yaml"), "--quiet", *args]) == 2
    assert capsys.readouterr().err.startswith(expected)
