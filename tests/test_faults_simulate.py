"""``hil-plant simulate --faults F``: the scenario frame by frame with the script's sensor,
actuator and plant faults; bus faults and bench triggers reported as not applicable; without
``--faults`` nothing changes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from hil_plant.cli import main

ROOT = Path(__file__).resolve().parent.parent
STEP = ROOT / "configs" / "scenarios" / "hst_current_step.yaml"


def read(path: Path) -> tuple[list[str], np.ndarray]:
    header = path.read_text().splitlines()[0].split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1)


def simulate(
    tmp_path: Path, name: str, faults: list[dict[str, Any]] | None, capsys: pytest.CaptureFixture[str]
) -> tuple[int, list[str], np.ndarray, dict[str, Any], str]:
    out = tmp_path / f"{name}.csv"
    args = ["simulate", "hst", "--json", "--scenario", str(STEP), "--duration", "1.0", "--out", str(out)]
    if faults is not None:
        script = tmp_path / f"{name}.yaml"
        script.write_text(yaml.safe_dump({"seed": 1, "faults": faults}))
        args += ["--faults", str(script)]
    status = main(args)
    captured = capsys.readouterr()
    header, rows = read(out)
    return status, header, rows, json.loads(captured.out.strip().splitlines()[-1]), captured.err


@pytest.fixture
def clean(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> tuple[list[str], np.ndarray]:
    status, header, rows, summary, _ = simulate(tmp_path, "clean", None, capsys)
    assert status == 0 and "faults" not in summary
    return header, rows


def test_an_empty_script_gives_the_same_rows_plus_an_active_faults_column(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], clean: tuple[list[str], np.ndarray]
) -> None:
    status, header, rows, summary, _ = simulate(tmp_path, "empty", [], capsys)
    assert status == 0
    assert header == [*clean[0], "active_faults"]
    np.testing.assert_array_equal(rows[:, :-1], clean[1])
    assert np.all(rows[:, -1] == 0)
    assert summary["faults"]["events"] == [] and summary["faults"]["not_applicable"] == []


def test_a_sensor_fault_changes_only_its_column_in_its_rows(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], clean: tuple[list[str], np.ndarray]
) -> None:
    entry = {"kind": "bias", "target": "speed_rad_s", "offset": 5.0, "at_s": 0.6, "duration_s": 0.2}
    status, header, rows, summary, _ = simulate(tmp_path, "bias", [entry], capsys)
    assert status == 0
    column = header.index("speed_rad_s")
    difference = rows[:, :-1] - clean[1]
    np.testing.assert_allclose(difference[600:800, column], 5.0)
    difference[600:800, column] = 0.0
    assert np.all(difference == 0.0)
    assert np.all(rows[600:800, -1] == 1) and rows[599, -1] == 0 and rows[800, -1] == 0
    assert [(e["event"], e["t_s"]) for e in summary["faults"]["events"]] == [("start", 0.6), ("end", 0.8)]


def test_a_condition_fires_on_the_row_whose_state_satisfies_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], clean: tuple[list[str], np.ndarray]
) -> None:
    entry = {"kind": "stuck", "target": "speed_rad_s", "when": "speed_rad_s > 60", "duration_s": 0.05}
    _, header, rows, summary, _ = simulate(tmp_path, "when", [entry], capsys)
    speed = clean[1][:, header.index("speed_rad_s")]
    first = int(np.argmax(speed > 60.0))
    (start,) = [e for e in summary["faults"]["events"] if e["event"] == "start"]
    assert start["t_s"] == pytest.approx(first * 1e-3)
    # stuck at the value sent in the row before
    assert np.all(rows[first : first + 50, header.index("speed_rad_s")] == speed[first - 1])


def test_actuator_and_plant_faults_act_on_the_model(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], clean: tuple[list[str], np.ndarray]
) -> None:
    faults = [
        {"kind": "valve_stuck", "target": "valve_current_mA", "value": 3.0, "at_s": 0.6, "duration_s": 0.1},
        {"kind": "supply_drop", "target": "Psupl_Pa", "factor": 0.5, "at_s": 0.8},
    ]
    status, header, rows, _, _ = simulate(tmp_path, "plant", faults, capsys)
    assert status == 0
    current, speed = header.index("valve_current_mA"), header.index("speed_rad_s")
    assert np.all(rows[600:700, current] == 3.0) and np.all(rows[700:, current] == 8.0)
    np.testing.assert_array_equal(rows[:600, :-1], clean[1][:600])
    # row 600: the faulted input is applied from t = 0.6 s, the readings are still those at 0.6 s
    np.testing.assert_array_equal(rows[600, current + 2 : -1], clean[1][600, current + 2 :])
    assert rows[699, speed] < clean[1][699, speed] - 10.0  # 3 mA instead of 8
    assert rows[-1, speed] < clean[1][-1, speed] - 10.0  # half the supply: a slower motor


def test_bus_faults_and_bench_triggers_are_reported_as_not_applicable(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], clean: tuple[list[str], np.ndarray]
) -> None:
    faults = [
        {"id": "lost", "kind": "silent", "target": "HstValveCmd", "at_s": 0.1, "duration_s": 0.1},
        {"id": "bench", "kind": "bias", "target": "speed_rad_s", "offset": 1.0, "on_bench": 3},
    ]
    status, _, rows, summary, err = simulate(tmp_path, "bus", faults, capsys)
    assert status == 0
    lines = err.strip().splitlines()
    script = tmp_path / "bus.yaml"
    assert lines == [
        f"warning: {script}: faults[0] (lost): not applicable in simulate: kind silent acts on CAN frames, "
        "and a batch run has no bus",
        f"warning: {script}: faults[1] (bench): not applicable in simulate: its on_bench trigger needs the "
        "test bench's FaultTrigger frames",
    ]
    assert [entry["id"] for entry in summary["faults"]["not_applicable"]] == ["lost", "bench"]
    np.testing.assert_array_equal(rows[:, :-1], clean[1])
    events = summary["faults"]["events"]
    assert [e["event"] for e in events] == ["start", "end"]
    assert all(e["applied"] is False for e in events)
