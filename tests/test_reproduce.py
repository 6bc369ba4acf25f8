"""Tests of ``hil-plant reproduce``: the papers' rows as tests, the metrics, and the command's output.

Where the model agrees with a paper the test asserts the paper's number with an honest tolerance.
Where it does not, the test asserts nothing the model does not do: it checks that the report says so
(the row is marked ``no`` or ``partly`` and carries a note), so a model change that fixes the
disagreement fails here until the row is re-judged.

The hst studies run once per module (with their figures, into a temporary folder); the cylinder runs
through the CLI, so the command itself is tested end to end.
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest

from hil_plant.acceptance.metrics import step_metrics
from hil_plant.cli import main
from hil_plant.config import resolve_config
from hil_plant.reproduce import dasgupta, hancu
from hil_plant.reproduce.judge import fmt, in_range, near, trend_agreement
from hil_plant.reproduce.papers import run_studies, studies
from hil_plant.reproduce.report import Reproduction, chosen_config_values, reproduce
from hil_plant.reproduce.results import JSON_FIELDS, Row

# ------------------------------------------------------------------------------------------------
# shared runs


@pytest.fixture(scope="module")
def hst_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Reproduction, list[str]]:
    lines: list[str] = []
    result = reproduce(tmp_path_factory.mktemp("reproduce_hst"), "hst", lines.append)
    return result, lines


@pytest.fixture(scope="module")
def hst(hst_run: tuple[Reproduction, list[str]]) -> dict[str, Row]:
    return {row.id: row for row in hst_run[0].rows}


@pytest.fixture(scope="module")
def cylinder_cli(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("reproduce_cylinder") / "out"
    assert main(["reproduce", "--out", str(out), "--only", "cylinder"]) == 0
    return out


@pytest.fixture(scope="module")
def cylinder() -> dict[str, Row]:
    return {row.id: row for outcome in run_studies("cylinder") for row in outcome.result.rows}


def _rows_with(rows: dict[str, Row], prefix: str) -> list[Row]:
    found = [row for key, row in rows.items() if key.startswith(prefix)]
    assert found, f"no rows {prefix}*"
    return found


# ------------------------------------------------------------------------------------------------
# step metrics and judging


def test_step_metrics_first_order_response() -> None:
    tau = 0.05
    t = np.arange(0.0, 1.0, 1e-3)
    y = np.where(t >= 0.1, 2.0 * (1.0 - np.exp(-(t - 0.1) / tau)), 0.0)
    m = step_metrics(t, y, 0.1)
    assert m.rise_time_s == pytest.approx(tau * math.log(9.0), rel=1e-2)
    assert m.delay_time_s == pytest.approx(tau * math.log(2.0), rel=1e-2)
    assert m.start_time_s == pytest.approx(-tau * math.log(0.98), rel=5e-2)
    assert m.overshoot_pct == pytest.approx(0.0, abs=1e-3)  # the final value is a tail mean
    assert m.settling_time_s == pytest.approx(tau * math.log(50.0), abs=2e-3)


def test_step_metrics_underdamped_overshoot_and_falling_step() -> None:
    zeta, wn = 0.5, 60.0
    t = np.arange(0.0, 1.5, 1e-4)
    wd = wn * math.sqrt(1.0 - zeta**2)
    unit = 1.0 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    expected = 100.0 * math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))
    assert step_metrics(t, 5.0 + 3.0 * unit, 0.0).overshoot_pct == pytest.approx(expected, rel=1e-3)
    # a falling step overshoots downwards; the metrics are measured in the step's direction
    assert step_metrics(t, 5.0 - 3.0 * unit, 0.0).overshoot_pct == pytest.approx(expected, rel=1e-3)


def test_step_metrics_zero_step_is_undefined() -> None:
    t = np.linspace(0.0, 1.0, 101)
    m = step_metrics(t, np.ones_like(t), 0.5)
    assert math.isnan(m.rise_time_s) and math.isnan(m.overshoot_pct)


def test_judging_rules() -> None:
    assert in_range(0.07, 0.05, 0.10) == "yes"
    assert in_range(0.12, 0.05, 0.10) == "partly"
    assert in_range(0.02, 0.05, 0.10) == "no"
    assert in_range(math.nan, 0.05, 0.10) == "no"
    assert near(316.0, 317.0, 0.03, 0.15) == "yes"
    assert near(571.0, 812.0, 0.03, 0.15) == "no"
    assert trend_agreement([3.0, 2.0, 1.0], increasing=False, dead_zone=0.1) == "yes"
    assert trend_agreement([3.0, 3.5, 1.0], increasing=False, dead_zone=0.1) == "partly"
    # numerical noise on a flat response is not a trend
    assert trend_agreement([1e-5, 2e-5, 3e-5], increasing=True, dead_zone=0.5) == "no"
    assert fmt(0.000123) == "1.23e-04" and fmt(87.46) == "87.5"


def test_row_refuses_an_unexplained_disagreement() -> None:
    with pytest.raises(ValueError, match="note"):
        Row("x", "p", "s", "1", "2", "no")
    with pytest.raises(ValueError, match="agrees"):
        Row("x", "p", "s", "1", "2", "maybe", "n")  # type: ignore[arg-type]


def test_only_selects_one_plant() -> None:
    assert {s.plant for s in studies("hst")} == {"hst"}
    assert {s.plant for s in studies("cylinder")} == {"cylinder"}
    assert len(studies()) == len(dasgupta.STUDIES) + len(hancu.STUDIES)
    with pytest.raises(ValueError):
        studies("pump")


# ------------------------------------------------------------------------------------------------
# Dasgupta 2006, where the model agrees


def test_torque_law_eq_5_1_within_a_few_percent(hst: dict[str, Row]) -> None:
    for row in _rows_with(hst, "dasgupta.eq5_1."):
        v = row.values
        assert v["model_Nm"] == pytest.approx(v["eq51_Nm"], rel=0.03, abs=0.02), row.id
        assert row.agrees == "yes"


def test_external_leakage_eq_3_11(hst: dict[str, Row]) -> None:
    exact = hst["dasgupta.eq3_11.external_leakage_exact"]
    assert exact.values["worst_relative_error"] < 0.01
    assert exact.agrees == "yes"
    approx = hst["dasgupta.eq3_11.external_leakage"]
    leaks = [v for k, v in approx.values.items() if k.startswith("leak_lpm_")]
    paper_lpm = 100e5 / 1.5e12 * 6e4
    assert all(v == pytest.approx(paper_lpm, rel=0.10) for v in leaks)
    # the Pmi + Pmo ~ Psupl approximation misses by more than 3 % at light load: the row says so
    if approx.values["worst_relative_error"] > 0.03:
        assert approx.agrees in ("partly", "no") and "Psupl" in approx.note


def test_operating_points_50_and_85_rad_s_within_3_to_8_mA(hst: dict[str, Row]) -> None:
    low = hst["dasgupta.operating_point_50rad_s"].values
    high = hst["dasgupta.operating_point_85rad_s"].values
    assert 3.0 <= low["current_mA"] < high["current_mA"] <= 8.0
    # the square wave's levels bracket both operating speeds
    assert low["speed_low_rad_s"] < 50.0 < 85.0 < low["speed_high_rad_s"]
    assert hst["dasgupta.operating_point_50rad_s"].agrees == "yes"
    assert hst["dasgupta.operating_point_85rad_s"].agrees == "yes"


@pytest.mark.parametrize("fig", [7, 8])
def test_rpl_step_rise_times_and_negligible_pressure_overshoot(hst: dict[str, Row], fig: int) -> None:
    for signal in ("speed", "pmi"):
        row = hst[f"dasgupta.fig{fig}.rise_time_{signal}"]
        assert 0.050 <= row.values["rise_time_s"] <= 0.100
        assert row.agrees == "yes"
    overshoot = hst[f"dasgupta.fig{fig}.pressure_overshoot"]
    assert overshoot.values["overshoot_pct"] < 5.0
    assert overshoot.agrees == "yes"


def test_fig7_ends_near_the_50_rad_s_operating_point(hst: dict[str, Row]) -> None:
    v = hst["dasgupta.fig7.pressure_overshoot"].values
    assert v["speed_initial"] > v["speed_final"]
    assert 45.0 < v["speed_final"] < 60.0


def test_lower_ripl_lowers_the_speed(hst: dict[str, Row]) -> None:
    row = hst["dasgupta.fig10.lower_ripl_lower_speed"]
    speeds = [row.values[f"speed_{i}"] for i in range(4)]
    assert all(b < a for a, b in itertools.pairwise(speeds))
    assert row.agrees == "yes"


def test_higher_rpl_higher_pressure_lower_speed_smaller_pressure_overshoot(hst: dict[str, Row]) -> None:
    p = hst["dasgupta.fig13.higher_rpl_higher_pressure"].values
    w = hst["dasgupta.fig13.higher_rpl_lower_speed"].values
    os_row = hst["dasgupta.fig13.higher_rpl_less_overshoot"]
    pressures = [p[f"pmi_{i}"] for i in range(4)]
    speeds = [w[f"speed_{i}"] for i in range(4)]
    pmi_os = [os_row.values[f"pmi_os_{i}"] for i in range(4)]
    assert all(b > a for a, b in itertools.pairwise(pressures))
    assert all(b < a for a, b in itertools.pairwise(speeds))
    assert all(b < a for a, b in itertools.pairwise(pmi_os))
    # the speed never overshoots in the model, so only half the statement is visible
    if max(os_row.values[f"speed_os_{i}"] for i in range(4)) < 0.5:
        assert os_row.agrees == "partly"


def test_stiffer_motor_plenum_shortens_the_pressure_delay(hst: dict[str, Row]) -> None:
    row = hst["dasgupta.fig11.delay_shrinks_with_ratio"]
    delays = [row.values[f"delay_pmi_s_{i}"] for i in range(4)]
    assert all(b < a for a, b in itertools.pairwise(delays))


def test_inertia_raises_the_pressure_overshoot_and_the_settling_time(hst: dict[str, Row]) -> None:
    v = hst["dasgupta.fig12.pressure_overshoot_grows_with_J"].values
    assert v["pmi_os_pct_J0.003"] > v["pmi_os_pct_J0.001"]
    assert v["settling_s_J0.003"] > v["settling_s_J0.001"]
    # the step lands on the paper's 50 rad/s operating point
    assert 3.0 < v["current_mA"] < 8.0


# ------------------------------------------------------------------------------------------------
# Dasgupta 2006, where the model disagrees: the report must say so


def test_fig12_missing_40_percent_overshoot_is_reported(hst: dict[str, Row]) -> None:
    row = hst["dasgupta.fig12.speed_overshoot_J0.003"]
    overshoot = row.values["speed_os_pct_J0.003"]
    if abs(overshoot - 40.0) > 20.0:
        assert row.agrees == "no"
        assert "damping ratio" in row.note
    # the explanation's number: an overdamped hydro-mechanical mode at J = 0.003
    if row.values["zeta_J0.003"] > 0.95:
        assert overshoot < 5.0


def test_fig12_inertia_trends_reported_as_they_are(hst: dict[str, Row]) -> None:
    v = hst["dasgupta.fig12.smaller_overshoot_J0.001"].values
    smaller = hst["dasgupta.fig12.smaller_overshoot_J0.001"]
    delay = hst["dasgupta.fig12.delay_longer_at_J0.001"]
    assert (smaller.agrees == "yes") == (v["speed_os_pct_J0.001"] < v["speed_os_pct_J0.003"] - 0.5)
    assert (delay.agrees == "yes") == (v["delay_s_J0.001"] > v["delay_s_J0.003"] + 0.5e-3)


def test_dead_band_timings_reported_as_they_are(hst: dict[str, Row]) -> None:
    paper = {"start": (0.010, 0.030), "delay": (0.040, 0.052), "rise": (0.060, 0.070)}
    for key, (p0, p1) in paper.items():
        row = hst[f"dasgupta.fig14.{key}_time"]
        added = row.values["with_s"] - row.values["without_s"]
        if added < 0.25 * (p1 - p0):
            assert row.agrees in ("partly", "no"), row.id
            assert "dead band adds" in row.note or "shortens" in row.note
    # the model's dead band costs about the time the spool takes to cross 1 mA, ~1 ms at 100 Hz
    start = hst["dasgupta.fig14.start_time"].values
    assert 0.0 <= start["with_s"] - start["without_s"] < 3e-3


def test_overdamped_responses_reported_as_disagreeing(hst: dict[str, Row]) -> None:
    ramp = hst["dasgupta.fig15.ramp_more_oscillatory"]
    if ramp.values["late_rms_rad_s"] < 0.1:
        assert ramp.agrees in ("partly", "no")
    kpm = hst["dasgupta.fig11.overshoot_grows_with_ratio"]
    assert kpm.agrees in ("partly", "no")
    # the pump plenum is quasi-static: moving the ratio through Kpp leaves the speed alone
    assert kpm.values["kpp_effect_rad_s"] < 0.1
    for row in hst.values():
        if row.agrees != "yes":
            assert row.note


# ------------------------------------------------------------------------------------------------
# Hancu 2005


def test_oscillation_grows_with_mass(cylinder: dict[str, Row]) -> None:
    row = cylinder["hancu.fig5.oscillation_grows_with_mass"]
    oscillation = [row.values[f"oscillation_mm_s_{i}"] for i in range(3)]
    assert oscillation[0] < oscillation[1] < oscillation[2]
    assert row.agrees == "yes"


def test_extending_speed_is_pump_limited(cylinder: dict[str, Row]) -> None:
    row = cylinder["hancu.max_speed_extend"]
    assert row.values["speed_mm_s"] == pytest.approx(3.8 / 60000.0 / 200e-6 * 1e3, rel=0.03)
    assert row.agrees == "yes"


def test_retracting_speed_shortfall_is_reported(cylinder: dict[str, Row]) -> None:
    row = cylinder["hancu.max_speed_retract"]
    speed, paper = row.values["speed_mm_s"], row.values["paper_mm_s"]
    assert paper == pytest.approx(812.0, abs=1.0)
    # the model cannot beat the bound its valve and relief set
    assert speed <= row.values["valve_bound_mm_s"] * 1.01
    if speed < 0.85 * paper:
        assert row.agrees == "no"
        assert "valve-limited" in row.note


def test_pid_tuning_degrades_from_1_to_20_kg(cylinder: dict[str, Row]) -> None:
    row = cylinder["hancu.fig6.pid_degrades_with_mass"]
    v = row.values
    assert v["worse_count"] >= 1
    assert v["residual_mm_2"] > v["residual_mm_0"] or v["overshoot_pct_2"] > v["overshoot_pct_0"]
    assert row.agrees == "yes"


# ------------------------------------------------------------------------------------------------
# the command's output


def test_cli_writes_figures_report_and_rows(cylinder_cli: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pngs = sorted(cylinder_cli.glob("*.png"))
    assert [p.name for p in pngs] == [
        "hancu_fig05_rectangular_spool_signal.png",
        "hancu_fig06_pid_step_response.png",
    ]
    for png in pngs:
        assert png.stat().st_size > 10_000
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (cylinder_cli / "report.md").read_text(encoding="utf-8")
    assert "| id | paper | statement | paper's value | model's value | agrees | note |" in report
    assert "hancu.max_speed_retract" in report and "Choices where the paper is silent" in report
    rows = json.loads((cylinder_cli / "rows.json").read_text(encoding="utf-8"))
    assert rows and all(tuple(row) == JSON_FIELDS for row in rows)
    assert all(row["agrees"] in ("yes", "partly", "no") for row in rows)
    assert {row["id"]: row["agrees"] for row in rows}["hancu.max_speed_extend"] == "yes"


def test_cli_progress_lines(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["reproduce", "--json", "--out", str(tmp_path / "o"), "--only", "cylinder"]) == 0
    captured = capsys.readouterr()
    assert "[1/2] Fig. 5" in captured.err and "[2/2] Fig. 6" in captured.err
    summary = json.loads(captured.out.strip().splitlines()[-1])
    assert summary["figures"] == 2 and summary["rows"] == 4


def test_cli_out_that_is_a_file_is_an_input_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "file"
    target.write_text("x")
    assert main(["reproduce", "--out", str(target)]) == 2
    assert capsys.readouterr().err.startswith("error: --out:")


def test_hst_figures_and_report(hst_run: tuple[Reproduction, list[str]]) -> None:
    result, lines = hst_run
    assert len(result.figures) == 9
    assert all(path.stat().st_size > 10_000 for path in result.figures)
    assert lines[0].startswith("[1/10] ") and lines[3] == "[4/10] Fig. 9 square-wave current"
    report = result.report_path.read_text(encoding="utf-8")
    table = [line for line in report.splitlines() if line.startswith("| `dasgupta.")]
    assert len(table) == len(result.rows)
    assert "kf_m3_s_per_mA_sqrtPa" in report


def test_chosen_config_values_read_from_the_configs() -> None:
    hst_keys = {key for key, _, _ in chosen_config_values(resolve_config("hst"))}
    assert {"kf_m3_s_per_mA_sqrtPa", "spool_wn_rad_s", "spool_zeta", "Pbp_Pa"} <= hst_keys
    assert "Rlkg_Nsm5" not in hst_keys  # a paper value
    cylinder_keys = {key for key, _, _ in chosen_config_values(resolve_config("cylinder"))}
    assert {"valve_rated_flow_m3_s", "coulomb_N", "pid_kp_pct_per_mm"} <= cylinder_keys
    assert "A1_m2" not in cylinder_keys
