"""``hil-plant simulate``: the CSV it writes, against golden headers and the plant's physics."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from hil_plant.cli import main
from hil_plant.rigs.cylinder.equations import CYLINDER
from hil_plant.rigs.hst.equations import HST

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = Path(__file__).resolve().parent / "golden"


def _read(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, encoding="utf-8") as handle:
        header = next(csv.reader(handle))
    return header, np.loadtxt(path, delimiter=",", skiprows=1)


def test_issue_example_scenario(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scenario = tmp_path / "step.yaml"
    scenario.write_text(
        "duration_s: 2.0\n"
        "inputs:\n"
        "  valve_current_mA: {kind: step, initial: 3.0, final: 8.0, at_s: 0.5}\n"
        "  load_resistance_Nsm5: {kind: constant, value: 5.0e9}\n"
    )
    out = tmp_path / "run.csv"
    status = main(
        [
            "simulate",
            str(ROOT / "configs/hst_dasgupta2006.yaml"),
            "--json",
            "--scenario",
            str(scenario),
            "--out",
            str(out),
        ]
    )
    assert status == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["frames"] == 2000
    header, rows = _read(out)
    assert header == (GOLDEN / "hst_header.txt").read_text().strip().split(",")
    assert header[0] == "time_s" and set(HST.output_names) <= set(header)
    assert rows.shape == (2001, len(header))
    assert np.allclose(np.diff(rows[:, 0]), 1e-3)
    speed = rows[:, header.index("speed_rad_s")]
    # steady at the 3 mA point before the step, at the 8 mA point at the end (Dasgupta 2006 Fig. 9)
    assert 30.0 < speed[400] < 42.0
    assert 85.0 < speed[-1] < 97.0


def test_set_overrides_inputs_and_params(tmp_path: Path) -> None:
    out = tmp_path / "run.csv"
    assert (
        main(
            [
                "simulate",
                "hst",
                "--set",
                "valve_current_mA=8",
                "--set",
                "params.J_kgm2=0.003",
                "--duration",
                "0.5",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    header, rows = _read(out)
    assert np.all(rows[:, header.index("valve_current_mA")] == 8.0)
    assert rows.shape[0] == 501


def test_cylinder_csv_and_golden_header(tmp_path: Path) -> None:
    out = tmp_path / "cyl.csv"
    assert (
        main(
            [
                "simulate",
                "cylinder",
                "--scenario",
                str(ROOT / "configs/scenarios/cylinder_rectangular.yaml"),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    header, rows = _read(out)
    assert header == (GOLDEN / "cylinder_header.txt").read_text().strip().split(",")
    assert set(CYLINDER.output_names) <= set(header)
    position = rows[:, header.index("position_mm")]
    assert position.max() - position.min() > 10.0
    assert np.all(np.isfinite(rows))


def test_output_folder_missing_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["simulate", "hst", "--duration", "0.01", "--out", str(tmp_path / "nope" / "x.csv")])
    assert status == 2
    assert "does not exist" in capsys.readouterr().err
