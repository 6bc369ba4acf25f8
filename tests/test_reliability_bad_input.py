"""A corpus of broken inputs (``tests/files/bad/``): each ends with ``error: <file>: <where>: <what>``
on stderr and exit status 2 at the CLI, never a traceback.

Plant configs go through ``hil-plant run --simulated-time`` (config, bus section and DBC are all
read there), scenarios through ``hil-plant simulate --scenario`` and fault scripts through
``hil-plant run --faults``. Errors found in a DBC name the DBC file and the config key path that
needed it.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from hil_plant.cli import main

BAD = Path(__file__).parent / "files" / "bad"

#: file in tests/files/bad -> (file the message must name, key path or place it must name)
CONFIG_CASES: dict[str, tuple[str, str]] = {
    "config_unknown_top_key.yaml": ("config_unknown_top_key.yaml", "extra_section: unknown key"),
    "config_unknown_param.yaml": ("config_unknown_param.yaml", "params.spool_zetaa: unknown key"),
    "config_wrong_type.yaml": ("config_wrong_type.yaml", "params.J_kgm2: must be a number"),
    "config_nan_param.yaml": ("config_nan_param.yaml", "params.J_kgm2: must be finite"),
    "config_negative_inertia.yaml": ("config_negative_inertia.yaml", "params.J_kgm2: -0.014 is outside"),
    "config_frame_zero.yaml": ("config_frame_zero.yaml", "solver.frame_s: 0 is outside"),
    "config_rx_timeout_text.yaml": (
        "config_rx_timeout_text.yaml",
        "bus.rx_timeout_cycles: must be an integer",
    ),
    "config_unknown_bus_key.yaml": ("config_unknown_bus_key.yaml", "bus.rx_timout: unknown key"),
    "config_reconnect_backoff.yaml": (
        "config_reconnect_backoff.yaml",
        "bus.reconnect.max_backoff_s: 0.5 is less than initial_backoff_s",
    ),
    "config_missing_signal.yaml": (
        "hil_plant.dbc",
        "bus.signals.readings.speed_rad_s: no signal 'SpeedMissing'",
    ),
    "config_dbc_mismatch.yaml": ("other_plant.dbc", "bus.signals.commands.valve_current_mA: no message"),
    "config_dbc_syntax.yaml": ("broken_syntax.dbc", "cannot load DBC"),
    "config_dbc_signal_outside_frame.yaml": ("broken_signal_outside_frame.dbc", "cannot load DBC"),
    "config_not_mapping.yaml": ("config_not_mapping.yaml", "<top level>: must be a mapping"),
    "config_yaml_syntax.yaml": ("config_yaml_syntax.yaml", "line 4, column 1: invalid YAML"),
    "config_initial_nan.yaml": ("config_initial_nan.yaml", "initial.valve_current_mA: must be finite"),
    "config_safe_value_out_of_range.yaml": (
        "config_safe_value_out_of_range.yaml",
        "bus.safe_values.valve_current_mA: 5000 is outside",
    ),
}
SCENARIO_CASES: dict[str, str] = {
    "scenario_unknown_kind.yaml": "inputs.valve_current_mA.kind: 'sawtooth' is not one of",
    "scenario_nan.yaml": "inputs.valve_current_mA.final: must be finite",
    "scenario_negative_duration.yaml": "duration_s: -1 is outside",
    "scenario_unknown_input.yaml": "inputs.valve_cmd_pct: unknown key",
    "scenario_wrong_type.yaml": "inputs.valve_current_mA.period_s: must be a number",
}
FAULT_CASES: dict[str, str] = {
    "faults_unknown_kind.yaml": "faults[0] (f1): kind: unknown kind 'gremlin'",
    "faults_unknown_key.yaml": "faults[0] (f1): colour: unknown key",
    "faults_nan_time.yaml": "faults[0] (f1): at_s: must be finite",
    "faults_unknown_target.yaml": "faults[0] (f1): target: 'position_mm' is not a reading",
    "faults_not_list.yaml": "faults: must be a list",
}


def _expect_clean_error(
    argv: list[str], file_name: str, where: str, capsys: pytest.CaptureFixture[str]
) -> None:
    status = main(argv)
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1] if err.strip() else ""
    assert status == 2, err
    assert "Traceback" not in err
    assert last.startswith("error: "), err
    # error: <file>: <where>: <what>, the file named by its path
    file_part = last[len("error: ") :].split(": ", 1)[0]
    assert Path(file_part).name == file_name, last
    assert where in last, last


def test_corpus_is_complete() -> None:
    """Every file in the corpus is exercised (a new one cannot sit there untested)."""
    used = {*CONFIG_CASES, *SCENARIO_CASES, *FAULT_CASES}
    helpers = {"broken_syntax.dbc", "broken_signal_outside_frame.dbc", "other_plant.dbc"}
    assert {path.name for path in BAD.iterdir()} == used | helpers


@pytest.mark.parametrize("name", sorted(CONFIG_CASES))
def test_bad_config(name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    file_name, where = CONFIG_CASES[name]
    argv = ["run", str(BAD / name), "--simulated-time", "--duration", "0.01", "--log", str(tmp_path)]
    _expect_clean_error(argv, file_name, where, capsys)


@pytest.mark.parametrize("name", sorted(SCENARIO_CASES))
def test_bad_scenario(name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["simulate", "hst", "--scenario", str(BAD / name), "--out", str(tmp_path / "out.csv")]
    _expect_clean_error(argv, name, SCENARIO_CASES[name], capsys)


@pytest.mark.parametrize("name", sorted(FAULT_CASES))
def test_bad_fault_script(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["run", "hst", "--faults", str(BAD / name), "--simulated-time", "--duration", "0.01"]
    _expect_clean_error(argv, name, FAULT_CASES[name], capsys)
