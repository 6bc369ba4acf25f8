"""Recorded runs for the gap diagnosis: bad input ends with an error naming the file and the column."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil_plant.cli import main
from hil_plant.errors import DataError
from hil_plant.gap.data import MeasuredRun, convert_mts_raw, read_measured, unit_mismatch
from hil_plant.rigs.hst.equations import HST

ROOT = Path(__file__).resolve().parent.parent
READINGS = HST.output_names
INPUTS = HST.input_names
DEFAULTS = {"load_resistance_Nsm5": 5.0e9}


def _write(path: Path, header: list[str], rows: np.ndarray) -> Path:
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(",".join(header) + "\n")
        for row in rows:
            handle.write(",".join("" if np.isnan(v) else f"{v:.6g}" for v in row) + "\n")
    return path


def _good_rows(n: int = 200) -> np.ndarray:
    t = np.arange(n) * 1e-3
    return np.column_stack([t, np.full(n, 5.0), np.full(n, 5e9), 50 + np.sin(t), 60 + np.cos(t)])


HEADER = ["time_s", "valve_current_mA", "load_resistance_Nsm5", "p_motor_in_bar", "speed_rad_s"]


def _read(path: Path) -> MeasuredRun:
    return read_measured(path, INPUTS, DEFAULTS, ("valve_current_mA",), READINGS)


def test_a_good_run_loads_on_a_uniform_grid(tmp_path: Path) -> None:
    run = _read(_write(tmp_path / "ok.csv", HEADER, _good_rows()))
    assert run.n == 200
    assert run.dt_s == pytest.approx(1e-3)
    assert set(run.readings) == {"p_motor_in_bar", "speed_rad_s"}


def test_missing_command_column_names_file_and_column(tmp_path: Path) -> None:
    path = _write(tmp_path / "no_cmd.csv", [HEADER[0], *HEADER[2:]], _good_rows()[:, [0, 2, 3, 4]])
    with pytest.raises(DataError) as info:
        _read(path)
    assert info.value.where == str(path)
    assert info.value.what.startswith("column 'valve_current_mA': missing")


def test_missing_time_column(tmp_path: Path) -> None:
    path = _write(tmp_path / "no_time.csv", HEADER[1:], _good_rows()[:, 1:])
    with pytest.raises(DataError, match="column 'time_s': missing"):
        _read(path)


def test_no_reading_to_compare(tmp_path: Path) -> None:
    path = _write(tmp_path / "no_read.csv", HEADER[:3], _good_rows()[:, :3])
    with pytest.raises(DataError, match="no reading to compare"):
        _read(path)


@pytest.mark.parametrize(
    ("column", "canonical"),
    [("speed_rpm", "speed_rad_s"), ("p_motor_in_psi", "p_motor_in_bar"), ("time_ms", "time_s")],
)
def test_wrong_unit_in_a_name_is_an_error(tmp_path: Path, column: str, canonical: str) -> None:
    header = list(HEADER)
    header[header.index(canonical)] = column
    path = _write(tmp_path / "units.csv", header, _good_rows())
    with pytest.raises(DataError) as info:
        _read(path)
    assert info.value.where == str(path)
    assert repr(column) in info.value.what and repr(canonical) in info.value.what


def test_extra_columns_that_are_not_units_are_allowed() -> None:
    assert unit_mismatch("speed_rad_s_filtered", ["speed_rad_s"]) is None
    assert unit_mismatch("position_cmd_mm", ["position_mm"]) is None
    assert unit_mismatch("force_kN", ["force_N"]) == "force_N"


def test_non_monotonic_time_names_the_row(tmp_path: Path) -> None:
    rows = _good_rows()
    rows[50, 0] = rows[48, 0]
    path = _write(tmp_path / "time.csv", HEADER, rows)
    with pytest.raises(DataError) as info:
        _read(path)
    assert "'time_s'" in info.value.what and "row 52" in info.value.what


def test_nan_run_names_the_column_and_first_row(tmp_path: Path) -> None:
    rows = _good_rows()
    rows[100:120, 4] = np.nan
    path = _write(tmp_path / "nan.csv", HEADER, rows)
    with pytest.raises(DataError) as info:
        _read(path)
    assert "'speed_rad_s'" in info.value.what and "20 NaN" in info.value.what and "row 102" in info.value.what


def test_text_in_a_cell(tmp_path: Path) -> None:
    path = _write(tmp_path / "text.csv", HEADER, _good_rows())
    lines = path.read_text().splitlines()
    lines[10] = lines[10].replace(lines[10].split(",")[3], "n/a?")
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match="'p_motor_in_bar': row 11"):
        _read(path)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="file not found"):
        _read(tmp_path / "absent.csv")


def test_irregular_sampling_is_resampled(tmp_path: Path) -> None:
    rows = _good_rows()
    rows[:, 0] = np.cumsum(np.where(np.arange(200) % 2, 0.5e-3, 1.5e-3))
    run = _read(_write(tmp_path / "jitter.csv", HEADER, rows))
    assert np.allclose(np.diff(run.time_s), run.dt_s)
    assert any("resampled" in note for note in run.notes)


def _spoil(kind: str) -> tuple[list[str], np.ndarray]:
    header, rows = list(HEADER), _good_rows()
    if kind == "missing":
        return [header[0], *header[2:]], rows[:, [0, 2, 3, 4]]
    if kind == "units":
        header[header.index("speed_rad_s")] = "speed_rpm"
    elif kind == "time":
        rows[50, 0] = rows[48, 0]
    elif kind == "nan":
        rows[100:120, 4] = np.nan
    return header, rows


@pytest.mark.parametrize(
    ("kind", "column", "what"),
    [
        ("missing", "valve_current_mA", "missing"),
        ("units", "speed_rpm", "wrong unit in the name"),
        ("time", "time_s", "not increasing at row 52"),
        ("nan", "speed_rad_s", "20 NaN"),
    ],
)
def test_cli_bad_input_is_one_line_error_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str, column: str, what: str
) -> None:
    path = _write(tmp_path / f"{kind}.csv", *_spoil(kind))
    status = main(["diagnose", "hst", "--measured", str(path), "--quiet"])
    err = capsys.readouterr().err
    assert status == 2
    # error: <file>: <column>: <what>, on one line
    assert err.startswith(f"error: {path}: column {column!r}: {what}"), err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_mts_converter_scales_the_channels(tmp_path: Path) -> None:
    raw = tmp_path / "raw.txt"
    raw.write_text(
        "Header Size:  7\nVersion:  2\nSampling Interval:  0.001\nSampling Rate:  1000\n"
        "Sample Count:  3\nDevice Serial Number:  0\n"
        "Sample Number, Date/Time, CHANNEL0, CHANNEL1, CHANNEL2, Events\n"
        "1, 06/29/2022 04:08:40.903 PM, -0.0200, -0.0157, -0.0159, DAQ Start\n"
        "2, 06/29/2022 04:08:40.904 PM, -0.0227, -0.0179, -0.0166\n"
        "3, 06/29/2022 04:08:40.905 PM, -0.0218, -0.0163, -0.0164\n"
    )
    out = tmp_path / "run.csv"
    assert convert_mts_raw(raw, out) == 3
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert out.read_text().splitlines()[0] == "time_s,position_cmd_mm,position_mm,force_N"
    assert data[0, 1] == pytest.approx(-0.159)
    assert data[0, 2] == pytest.approx(-0.200)
    assert data[0, 3] == pytest.approx(-0.0157 * 9806.65, abs=0.01)
    assert data[2, 0] == pytest.approx(0.002)


def test_shipped_real_data_matches_its_readme() -> None:
    run = read_measured(
        ROOT / "data/mts_mr_damper/chirp_1A.csv.gz",
        ("position_cmd_mm",),
        {},
        ("position_cmd_mm",),
        ("position_mm", "force_N"),
    )
    assert run.n == 59100
    assert run.readings["force_N"].min() == pytest.approx(-2072.1, abs=1.0)
    assert run.readings["force_N"].max() == pytest.approx(1677.9, abs=1.0)


MTS_READINGS = ("position_mm", "force_N")


def _mts_rows(n: int = 200) -> np.ndarray:
    t = np.arange(n) * 1e-3
    return np.column_stack([t, np.sin(t), np.sin(t) + 0.01, 100.0 * np.cos(t)])


def test_a_renamed_reading_is_not_compared_and_the_run_says_which_column_it_may_be(tmp_path: Path) -> None:
    path = _write(
        tmp_path / "run.csv", ["time_s", "position_cmd_mm", "position_mm", "load_force"], _mts_rows()
    )
    run = read_measured(path, ("position_cmd_mm",), {}, ("position_cmd_mm",), MTS_READINGS)
    assert set(run.readings) == {"position_mm"}
    assert run.missing_readings == {
        "force_N": "no column 'force_N'; if 'load_force' holds it, name that column 'force_N'"
    }
    # a column of no known name and no likeness is listed, so the user can tell what was read
    path = _write(tmp_path / "other.csv", ["time_s", "position_cmd_mm", "position_mm", "cell_2"], _mts_rows())
    run = read_measured(path, ("position_cmd_mm",), {}, ("position_cmd_mm",), MTS_READINGS)
    assert run.missing_readings == {"force_N": "no column 'force_N' (columns not known here: cell_2)"}
    # the force in another unit keeps its error: a unit mix-up is never a missing reading
    path = _write(tmp_path / "kn.csv", ["time_s", "position_cmd_mm", "position_mm", "force_kN"], _mts_rows())
    with pytest.raises(DataError) as info:
        read_measured(path, ("position_cmd_mm",), {}, ("position_cmd_mm",), MTS_READINGS)
    assert info.value.what.startswith(
        "column 'force_kN': wrong unit in the name; the canonical signal is 'force_N'"
    )


def test_diagnose_notes_on_stderr_each_reading_it_will_not_compare(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import hil_plant.gap.diagnosis as diagnosis

    def stop(*args: object, **kwargs: object) -> None:
        raise DataError("diagnose", "stopped by the test")  # the notes come before any fit

    monkeypatch.setattr(diagnosis, "diagnose", stop)
    path = _write(
        tmp_path / "run.csv", ["time_s", "position_cmd_mm", "position_mm", "load_force"], _mts_rows()
    )
    config = str(ROOT / "configs" / "mts_press_mr_damper.yaml")
    assert main(["diagnose", config, "--measured", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0] == (
        f"note: {path}: force_N is not compared: no column 'force_N'; "
        "if 'load_force' holds it, name that column 'force_N'"
    )
    assert err[1] == "error: diagnose: stopped by the test"


def test_not_compared_says_why_for_each_reading_left_out(tmp_path: Path) -> None:
    from hil_plant.gap.options import Options
    from hil_plant.gap.plants import gap_plant
    from hil_plant.gap.start import not_compared

    path = _write(
        tmp_path / "run.csv", ["time_s", "position_cmd_mm", "position_mm", "load_force"], _mts_rows()
    )
    run = read_measured(path, ("position_cmd_mm",), {}, ("position_cmd_mm",), MTS_READINGS)
    plant = gap_plant("mts_press")
    why = not_compared(plant, [run], ["position_mm"], Options())
    assert why == {"force_N": f"{run.missing_readings['force_N']} in {path}"}
    hst = gap_plant("hst")
    full = _read(_write(tmp_path / "hst.csv", HEADER, _good_rows()))
    why = not_compared(hst, [full], ["speed_rad_s"], Options(exclude_signals=("p_motor_in_bar",)))
    assert why["p_motor_in_bar"] == "withheld (--withhold)"
    assert why["angle_rad"].startswith("no column 'angle_rad'")
    assert set(why) == set(READINGS) - {"speed_rad_s"}
