"""Configs and scenarios at the boundary: every waveform kind, and every kind of bad input ending
with ``error: <file>: <key path>: <what>`` and exit status 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil_plant.cli import main
from hil_plant.config import load_config, resolve_config
from hil_plant.errors import ConfigError
from hil_plant.rigs.hst.equations import HST
from hil_plant.scenario import parse_scenario, prbs_bits

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def _matrix(inputs: dict, duration: float = 1.0) -> np.ndarray:
    scenario = parse_scenario({"duration_s": duration, "inputs": inputs}, HST, "s.yaml")
    return scenario.input_matrix(HST, 1e-3, {"load_resistance_Nsm5": 5e9})


def test_shipped_configs_load() -> None:
    for name in ("hst", "cylinder", "mts_press"):
        config = load_config(resolve_config(name))
        assert config.model.name == name
        assert not config.params.problems()


def test_step_waveform_of_the_issue() -> None:
    u = _matrix({"valve_current_mA": {"kind": "step", "initial": 3.0, "final": 8.0, "at_s": 0.5}})
    assert u.shape == (1000, 2)
    assert np.all(u[:500, 0] == 3.0) and np.all(u[500:, 0] == 8.0)
    assert np.all(u[:, 1] == 5e9)


def test_square_ramp_sine_table() -> None:
    square = _matrix({"valve_current_mA": {"kind": "square", "low": 3, "high": 8, "period_s": 0.2}})[:, 0]
    assert square[0] == 8 and square[99] == 8 and square[100] == 3 and square[200] == 8
    ramp = _matrix(
        {"valve_current_mA": {"kind": "ramp", "initial": 0, "final": 10, "start_s": 0.2, "end_s": 0.7}}
    )
    assert ramp[0, 0] == 0 and ramp[450, 0] == pytest.approx(5.0) and ramp[-1, 0] == 10
    sine = _matrix({"valve_current_mA": {"kind": "sine", "amplitude": 2, "frequency_hz": 5, "offset": 4}})
    assert sine[:, 0].max() == pytest.approx(6.0, abs=1e-3) and sine[100, 0] == pytest.approx(4.0, abs=1e-9)
    table = _matrix({"valve_current_mA": {"kind": "table", "points": [[0, 0], [0.5, 5], [1.0, 5]]}})
    assert table[250, 0] == pytest.approx(2.5)
    held = _matrix(
        {"valve_current_mA": {"kind": "table", "points": [[0, 1], [0.5, 5]], "interpolation": "hold"}}
    )
    assert held[499, 0] == 1 and held[500, 0] == 5


def test_chirp_sweeps_its_band() -> None:
    u = _matrix({"valve_current_mA": {"kind": "chirp", "amplitude": 1, "f0_hz": 1, "f1_hz": 40}}, 2.0)[:, 0]
    crossings = np.flatnonzero(np.diff(np.sign(u)) != 0)
    gaps = np.diff(crossings)
    assert gaps[:3].mean() > 4 * gaps[-3:].mean()  # the frequency rises


def test_multisine_peak_and_prbs() -> None:
    u = _matrix({"valve_current_mA": {"kind": "multisine", "amplitude": 3, "frequencies_hz": [1, 3, 7, 13]}})
    assert np.max(np.abs(u[:, 0])) <= 3.0 + 1e-6
    assert np.max(np.abs(u[:, 0])) > 2.5
    bits = prbs_bits(9, 1, 511 * 2)
    assert np.array_equal(bits[:511], bits[511:])  # maximum length 2^9 - 1
    assert abs(bits[:511].sum() - 256) <= 1  # balanced: 256 ones in a period
    prbs = _matrix({"valve_current_mA": {"kind": "prbs", "low": 2, "high": 6, "bit_s": 0.01}})[:, 0]
    assert set(np.unique(prbs)) == {2.0, 6.0}
    assert np.all(prbs[:10] == prbs[0])  # held for one bit


BAD_SCENARIOS = [
    (
        {"inputs": {"valve_current_mA": {"kind": "wobble"}}},
        "inputs.valve_current_mA.kind: 'wobble' is not one of",
    ),
    (
        {"inputs": {"valve_current_mA": {"kind": "step", "initial": 1}}},
        "inputs.valve_current_mA.at_s: missing",
    ),
    ({"inputs": {"valve_current_mA": {"kind": "constant", "value": "abc"}}}, "must be a number"),
    ({"inputs": {"valve_current_mA": {"kind": "constant", "value": float("nan")}}}, "must be finite"),
    ({"inputs": {"speed_rad_s": {"kind": "constant", "value": 1}}}, "inputs.speed_rad_s: unknown key"),
    ({"inputs": {"valve_current_mA": {"kind": "constant", "value": 1, "extra": 2}}}, "extra: unknown key"),
    ({"duration_s": -1}, "duration_s: -1 is outside"),
    ({"inputs": {"load_resistance_Nsm5": {"kind": "constant", "value": -5e9}}}, "leaves the input's range"),
    (
        {
            "inputs": {
                "valve_current_mA": {"kind": "ramp", "initial": 0, "final": 1, "start_s": 1, "end_s": 0.5}
            }
        },
        "end_s: must be after start_s",
    ),
    ({"inputs": {"valve_current_mA": {"kind": "table", "points": [[0, 1], [0, 2]]}}}, "times must increase"),
    ({"surprise": 1}, "surprise: unknown key"),
    ({"inputs": ["not", "a", "map"]}, "inputs: must be a mapping"),
]


@pytest.mark.parametrize(("data", "message"), BAD_SCENARIOS)
def test_bad_scenarios_name_the_key(data: dict, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_scenario(data, HST, "bad.yaml")
    assert str(info.value).startswith("bad.yaml: ")
    assert message in str(info.value)


BAD_CONFIG_EDITS = [
    ("params:\n  J_kgm2: .nan\n", "params.J_kgm2: must be finite"),
    ("params:\n  J_kgm2: heavy\n", "params.J_kgm2: must be a number"),
    ("params:\n  Dm_m3_rad: -1.0e-6\n", "params.Dm_m3_rad: -1e-06 is outside the physical range"),
    ("params:\n  Psupl_Pa: 5.0e5\n", "params.Psupl_Pa: supply 500000 Pa must be above boost"),
    ("params:\n  no_such_param: 1\n", "params.no_such_param: unknown key"),
    ("params:\n  dead_band_enabled: maybe\n", "params.dead_band_enabled: must be true or false"),
    ("solver:\n  substeps: 0\n", "solver.substeps: 0 is outside"),
    ("solver:\n  substeps: 2.5\n", "solver.substeps: must be an integer"),
    ("colour: red\n", "colour: unknown key"),
]


@pytest.mark.parametrize(("extra", "message"), BAD_CONFIG_EDITS)
def test_bad_configs_exit_2_with_file_and_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: str, message: str
) -> None:
    config = tmp_path / "bad.yaml"
    text = "plant: hst\n" + extra
    config.write_text(text)
    status = main(["simulate", str(config), "--duration", "0.01", "--out", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith(f"error: {config}: ")
    assert message in err
    assert "Traceback" not in err
    assert not (tmp_path / "x.csv").exists()


def test_negative_volume_and_inverted_limits(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "cyl.yaml"
    config.write_text("plant: cylinder\nparams:\n  V01_m3: -8.0e-5\n")
    assert main(["simulate", str(config), "--out", str(tmp_path / "x.csv")]) == 2
    assert "params.V01_m3" in capsys.readouterr().err
    config.write_text("plant: cylinder\nparams:\n  A2_m2: 3.0e-4\n")
    assert main(["simulate", str(config), "--out", str(tmp_path / "x.csv")]) == 2
    assert "params.A2_m2: annulus area" in capsys.readouterr().err


def test_yaml_syntax_duplicate_keys_and_missing_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "broken.yaml"
    config.write_text("plant: hst\nparams: [1, 2\n")
    assert main(["simulate", str(config), "--out", str(tmp_path / "x.csv")]) == 2
    assert "invalid YAML" in capsys.readouterr().err
    config.write_text("plant: hst\nplant: cylinder\n")
    assert main(["simulate", str(config), "--out", str(tmp_path / "x.csv")]) == 2
    assert "duplicate key 'plant'" in capsys.readouterr().err
    assert main(["simulate", str(tmp_path / "none.yaml"), "--out", str(tmp_path / "x.csv")]) == 2
    assert "none.yaml: file not found" in capsys.readouterr().err


def test_bad_set_and_duration(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = str(tmp_path / "x.csv")
    assert main(["simulate", "hst", "--set", "valve_current_mA", "--out", out]) == 2
    assert "expected key=value" in capsys.readouterr().err
    assert main(["simulate", "hst", "--set", "valve_current_mA=inf", "--out", out]) == 2
    assert "must be finite" in capsys.readouterr().err
    assert main(["simulate", "hst", "--duration", "-1", "--out", out]) == 2
    assert "--duration" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["simulate", "hst"])
    assert info.value.code == 2
    assert "error: hil-plant simulate: the following arguments are required: --out" in capsys.readouterr().err


def test_scenario_values_outside_input_limits_fail_at_load(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="leaves the input's range"):
        parse_scenario(
            {"inputs": {"valve_current_mA": {"kind": "sine", "amplitude": 1e4, "frequency_hz": 1}}},
            HST,
            "s.yaml",
        )
