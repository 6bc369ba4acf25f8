"""Campaign specs, their points and their output folder, without a cluster (hil_plant.campaign).

Bad specs end in ``error: <file>: <key>: <what>`` with exit status 2; the draws of a point depend on
the seed and its index alone; a Latin hypercube puts one sample in every stratum; the folder of one
spec refuses another; the table falls back to CSV without pyarrow; the report links failing points.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from hil_plant.campaign.expand import design_matrix, expand
from hil_plant.campaign.report import write_report
from hil_plant.campaign.spec import load_spec
from hil_plant.campaign.store import CampaignStore, write_results
from hil_plant.cli import main
from hil_plant.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
PLAN = str(ROOT / "configs" / "acceptance" / "hst_speed.yaml")


def _mc_spec(draws: int = 5, seed: int = 7, **variables: Any) -> dict[str, Any]:
    return {
        "name": "mc",
        "config": "hst",
        "seed": seed,
        "produce": "simulate",
        "simulate": {"duration_s": 0.2},
        "axes": {
            "monte_carlo": {
                "draws": draws,
                "variables": variables
                or {
                    "J": {"distribution": "uniform", "low": 0.8, "high": 1.2, "scales": ["J_kgm2"]},
                    "leakage": {
                        "distribution": "loguniform",
                        "low": 0.3,
                        "high": 3.0,
                        "divides": ["Rlkg_Nsm5", "Ripl_Nsm5"],
                    },
                },
            }
        },
    }


def _write(tmp_path: Path, data: dict, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _variables(spec: dict) -> dict:
    return spec["axes"]["monte_carlo"]["variables"]


def _bad(edit: Callable[[dict], object]) -> Callable[[], dict]:
    def build() -> dict:
        spec = _mc_spec()
        edit(spec)
        return spec

    return build


BAD_SPECS = [
    # (what is edited, the key path in the error, a piece of what it says)
    (
        _bad(lambda s: s["axes"].update(gird=s["axes"].pop("monte_carlo"))),
        "axes.gird",
        "did you mean `grid`?",
    ),
    (_bad(lambda s: s.update(sead=1)), "sead", "did you mean `seed`?"),
    (_bad(lambda s: s.update(config="hts")), "config", "did you mean `hst`?"),
    (_bad(lambda s: s.update(produce="acceptence")), "produce", "did you mean `acceptance`?"),
    (
        _bad(lambda s: _variables(s)["J"].update(distribution="unifrom")),
        "axes.monte_carlo.variables.J.distribution",
        "did you mean `uniform`?",
    ),
    (
        _bad(lambda s: _variables(s)["leakage"].update(low=0.0)),
        "axes.monte_carlo.variables.leakage.low",
        "log-uniform range must be above 0",
    ),
    (
        _bad(lambda s: _variables(s)["J"].update(high=0.5)),
        "axes.monte_carlo.variables.J.high",
        "must be above low",
    ),
    (
        _bad(lambda s: _variables(s)["J"].update(mean=1.0)),
        "axes.monte_carlo.variables.J.mean",
        "unknown key",
    ),
    (
        _bad(lambda s: _variables(s)["J"].update(scales=["J_kgm"])),
        "axes.monte_carlo.variables.J.scales",
        "did you mean `J_kgm2`?",
    ),
    (
        _bad(lambda s: s["axes"].update(grid={"Rpl": {"values": [], "sets": "Ripl_Nsm5"}})),
        "axes.grid.Rpl.values",
        "empty range",
    ),
    (
        _bad(
            lambda s: s["axes"].update(grid={"J": {"from": 1.0, "to": 1.0, "count": 3, "scales": "J_kgm2"}})
        ),
        "axes.grid.J.to",
        "empty range",
    ),
    (_bad(lambda s: s["axes"]["monte_carlo"].update(draws=0)), "axes.monte_carlo.draws", "outside"),
    (_bad(lambda s: s["axes"].update(plans=[PLAN])), "axes.plans", "has no plans axis"),
    (
        _bad(lambda s: s.update(produce="acceptance", simulate=None, acceptance={"plan": "missing.yaml"})),
        "acceptance.plan",
        "no such file",
    ),
    (
        _bad(lambda s: s["simulate"].update(readings=["speed_rad"])),
        "simulate.readings[0]",
        "did you mean `speed_rad_s`?",
    ),
]


@pytest.mark.parametrize(("build", "key", "what"), BAD_SPECS)
def test_a_bad_spec_names_its_file_and_key_and_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], build: Callable[[], dict], key: str, what: str
) -> None:
    data = build()
    data = {k: v for k, v in data.items() if v is not None}
    path = _write(tmp_path, data)
    status = main(["campaign", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.startswith(f"error: {path}: {key}: "), err
    assert what in err
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()  # nothing ran, nothing written


def test_a_draw_outside_a_parameters_bounds_is_a_spec_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # a normal inertia with a wide spread draws a negative J somewhere among 200 draws
    spec = _mc_spec(200, J={"distribution": "normal", "mean": 0.014, "std": 0.02, "sets": "J_kgm2"})
    path = _write(tmp_path, spec)
    assert main(["campaign", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}: axes: point p"), err
    assert "params.J_kgm2" in err


def test_monte_carlo_draws_depend_on_the_seed_and_index_alone(tmp_path: Path) -> None:
    few = expand(load_spec(_write(tmp_path, _mc_spec(draws=3), "few.yaml")))
    many = expand(load_spec(_write(tmp_path, _mc_spec(draws=40), "many.yaml")))
    again = expand(load_spec(_write(tmp_path, _mc_spec(draws=40), "again.yaml")))
    other = expand(load_spec(_write(tmp_path, _mc_spec(draws=3, seed=8), "other.yaml")))
    assert [p.params for p in few] == [p.params for p in many[:3]]
    assert [p.params for p in many] == [p.params for p in again]
    assert [p.params for p in few] != [p.params for p in other]
    # within the distributions' ranges, and each target moved by its rule
    nominal_j = 0.014
    for point in many:
        assert 0.8 <= point.inputs["J"] <= 1.2
        assert 0.3 <= point.inputs["leakage"] <= 3.0
        assert point.params["J_kgm2"] == pytest.approx(nominal_j * point.inputs["J"])
        assert point.params["Rlkg_Nsm5"] == pytest.approx(1.5e12 / point.inputs["leakage"])
    # log-uniform: as many draws below 1 as above, roughly (x0.3..x3 is symmetric in log)
    below = sum(p.inputs["leakage"] < 1.0 for p in many)
    assert 10 <= below <= 30


def test_a_latin_hypercube_puts_one_sample_in_every_stratum(tmp_path: Path) -> None:
    spec = _mc_spec()
    spec["axes"] = {
        "latin_hypercube": {
            "samples": 16,
            "variables": {
                "J": {"distribution": "uniform", "low": 0.0, "high": 1.0, "scales": "J_kgm2"},
                "T": {"distribution": "uniform", "low": 0.0, "high": 1.0, "scales": "Tst_Nm"},
            },
        }
    }
    values = design_matrix(load_spec(_write(tmp_path, spec)))
    assert values.shape == (16, 2)
    for column in values.T:
        assert sorted(np.floor(column * 16).astype(int)) == list(range(16))


def test_the_points_are_the_product_of_the_axes_in_a_fixed_order(tmp_path: Path) -> None:
    spec: dict[str, Any] = {
        "config": "hst",
        "produce": "simulate",
        "simulate": {"duration_s": 0.1},
        "axes": {
            "faults": [None, str(ROOT / "configs" / "faults" / "hst_motor_leak.yaml")],
            "grid": {
                "J": {"values": [0.01, 0.02], "sets": "J_kgm2"},
                "Tst": {"from": 1.0, "to": 4.0, "count": 3, "spacing": "log", "sets": "Tst_Nm"},
            },
        },
    }
    points = expand(load_spec(_write(tmp_path, spec)))
    assert len(points) == 2 * 2 * 3
    assert [p.point_id for p in points[:2]] == ["p00000", "p00001"]
    assert [p.inputs["faults"] for p in points] == ["none"] * 6 + ["hst_motor_leak.yaml"] * 6
    assert [p.params["J_kgm2"] for p in points[:6]] == [0.01] * 3 + [0.02] * 3
    assert [round(p.params["Tst_Nm"], 9) for p in points[:3]] == [1.0, 2.0, 4.0]


def test_the_folder_of_one_spec_refuses_another(tmp_path: Path) -> None:
    first = load_spec(_write(tmp_path, _mc_spec(seed=1), "a.yaml"))
    second = load_spec(_write(tmp_path, _mc_spec(seed=2), "b.yaml"))
    out = tmp_path / "out"
    CampaignStore(out, first)
    CampaignStore(out, first)  # the same spec: a resume
    with pytest.raises(ConfigError, match="made from another spec"):
        CampaignStore(out, second)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="not a campaign's folder"):
        CampaignStore(tmp_path / "other", first)


def test_a_point_cut_short_by_a_crash_is_not_finished_and_runs_again(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    spec = load_spec(_write(tmp_path, _mc_spec(seed=1), "a.yaml"))
    store = CampaignStore(tmp_path / "out", spec)
    first, second, third = _records()
    store.write_point(first, {})
    real_write_bytes = Path.write_bytes

    def crash_mid_write(path: Path, data: bytes) -> int:  # the process dies half-way through
        real_write_bytes(path, data[: len(data) // 2])
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Path, "write_bytes", crash_mid_write)
    with pytest.raises(OSError):
        store.write_point(second, {})
    monkeypatch.undo()
    # a point's JSON that a crash (or a file system that lost its tail) left cut short
    text = json.dumps(third)
    (store.points_dir / f"{third['id']}.json").write_text(text[: len(text) // 2], encoding="utf-8")
    resumed = CampaignStore(tmp_path / "out", spec).finished()
    assert list(resumed) == [first["id"]]  # the other two are run again on resume
    assert resumed[first["id"]]["outputs"] == first["outputs"]
    assert not (store.points_dir / f"{second['id']}.json").exists()


def _records() -> list[dict[str, Any]]:
    return [
        {
            "id": f"p0000{i}",
            "index": i,
            "inputs": {"plan": "hst_speed.yaml", "J": 0.9 + 0.1 * i, "leakage": 1.0 + i},
            "passed": i != 1,
            "error": None,
            "worst_ratio": 0.5 if i != 1 else 1.7,
            "worst_criterion": "step1.rise_time_s",
            "failures": [] if i != 1 else ["step1.rise_time_s 0.2 s (<= 0.12 s)"],
            "outputs": {"step1.rise_time_s": 0.06 if i != 1 else 0.2},
            "run": {"run_id": f"r{i}", "wall_s": 1.0},
            "report": "points/p00001/report.html" if i == 1 else None,
        }
        for i in range(3)
    ]


def test_results_table_is_parquet_or_csv_without_pyarrow(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    path = write_results(tmp_path, _records())
    assert path.name == "results.parquet"
    table = pq.read_table(path).to_pylist()
    assert [row["point"] for row in table] == ["p00000", "p00001", "p00002"]
    assert [row["passed"] for row in table] == [True, False, True]
    assert table[1]["step1.rise_time_s"] == 0.2
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    path = write_results(tmp_path, _records())
    assert path.name == "results.csv"
    assert not (tmp_path / "results.parquet").exists()
    lines = path.read_text().splitlines()
    assert lines[0].split(",")[:3] == ["point", "index", "passed"]
    assert lines[2].startswith("p00001,1,False")


def test_report_shows_the_worst_point_first_and_links_its_report(tmp_path: Path) -> None:
    spec = load_spec(_write(tmp_path, _mc_spec()))
    path = write_report(tmp_path, spec, _records(), {"points_total": 3, "wall_s": 1.0, "workers": 2})
    page = path.read_text()
    assert '<a href="points/p00001/report.html">p00001</a>' in page
    rows = page.split("Points, worst first")[1]
    assert rows.index("p00001") < rows.index("p00000") < rows.index("p00002")
    assert (tmp_path / "plots" / "pass_fail.png").stat().st_size > 1000
    assert "2 passed" in page


def test_a_swept_pressure_reads_in_bar_and_a_wide_table_scrolls_in_the_page(tmp_path: Path) -> None:
    from hil_plant.campaign.report import display_unit

    assert display_unit("Psupl_Pa") == ("Psupl [bar]", 1.0e-5)
    assert display_unit("J") == ("J", 1.0)
    variables: dict[str, Any] = {"Psupl_Pa": {"distribution": "uniform", "low": 8.0e6, "high": 1.1e7}}
    spec = load_spec(_write(tmp_path, _mc_spec(**variables)))
    records = _records()
    for i, record in enumerate(records):
        record["inputs"] = {"Psupl_Pa": 8.0e6 + 1.5e6 * i}
    page = write_report(tmp_path, spec, records, {"points_total": 3}).read_text()
    table = page.split("Points, worst first")[1]
    assert "<th>Psupl [bar]</th>" in table and "Psupl_Pa" not in table
    assert "<td>95</td>" in table and "9.5e+06" not in table  # 9.5e6 Pa is 95 bar
    assert '<div style="overflow-x: auto; max-width: 100%"><table' in table


def test_the_shipped_example_expands_to_200_checked_points() -> None:
    spec = load_spec(ROOT / "configs" / "campaigns" / "hst_tolerance_mc.yaml")
    points = expand(spec)
    assert len(points) == 200
    supply = [p.params["Psupl_Pa"] for p in points]
    assert min(supply) >= 8.0e6 and max(supply) <= 1.1e7
    assert json.dumps(points[0].inputs)  # a row's inputs are plain data


SHORT_PLAN = {
    "name": "short",
    "config": "hst",
    "signal": "speed_rad_s",
    "initial": {"setpoint": 50.0, "load_resistance_Nsm5": 7.5e9},
    "settle_s": 0.3,
    "steps": [
        {
            "name": "step 50 -> 60 rad/s",
            "duration_s": 0.4,
            "setpoint": 60.0,
            "criteria": {"rise_time_s": 0.12, "settling_time_s": {"max": 0.3, "band_pct": 2}},
        }
    ],
}


def test_acceptance_points_give_verdicts_metrics_and_a_failing_points_report(tmp_path: Path) -> None:
    from hil_plant.campaign.point import run_point
    from hil_plant.campaign.run import point_task, record_of

    _write(tmp_path, SHORT_PLAN, "short.yaml")
    spec_data = {
        "produce": "acceptance",
        "acceptance": {"plan": "short.yaml", "plots": False},
        "axes": {
            "controllers": ["reference", "hil_plant.acceptance.testing_controllers:HighGainController"],
            "grid": {"J": {"values": [1.0], "scales": "J_kgm2"}},
        },
    }
    spec = load_spec(_write(tmp_path, spec_data))
    points = expand(spec)
    outputs = [run_point(point_task(spec, p)) for p in points]
    good, bad = (record_of(p, o) for p, o in zip(points, outputs, strict=True))
    assert good["passed"] and good["error"] is None, good
    assert good["outputs"]["criteria_failed"] == 0.0
    assert 0.0 < good["outputs"]["step1.rise_time_s"] < 0.12
    assert good["worst_ratio"] is not None and good["worst_ratio"] <= 1.0
    assert not outputs[0].files  # a passing point writes no report
    # the 20x gain limit-cycles: it fails, its worst criterion among its failures
    assert not bad["passed"] and bad["error"] is None
    assert bad["outputs"]["criteria_failed"] >= 1.0
    assert any(f.startswith(f"{bad['worst_criterion']} ") for f in bad["failures"]), bad["failures"]
    assert {"report.html", "junit.xml", "results.json", "trace.csv"} <= set(outputs[1].files)
    CampaignStore(tmp_path / "out", spec).write_point(bad, outputs[1].files)
    assert (tmp_path / "out" / "points" / "p00001" / "report.html").is_file()
    assert json.loads((tmp_path / "out" / "points" / "p00001.json").read_text())["report"] == (
        "points/p00001/report.html"
    )


def test_a_fault_script_axis_changes_the_points_it_applies_to(tmp_path: Path) -> None:
    from hil_plant.campaign.run import run_serial

    spec_data = {
        "config": "hst",
        "produce": "simulate",
        "simulate": {
            "scenario": str(ROOT / "configs" / "scenarios" / "hst_current_step.yaml"),
            "duration_s": 1.6,
            "readings": ["speed_rad_s"],
        },
        "axes": {"faults": [None, str(ROOT / "configs" / "faults" / "hst_motor_leak.yaml")]},
    }
    spec = load_spec(_write(tmp_path, spec_data))
    clean, leaking = run_serial(spec, expand(spec))
    assert clean["passed"] and leaking["passed"]
    # the cross-port leak (x30 from 1 s on) costs the motor speed at the same valve current
    assert leaking["outputs"]["speed_rad_s.final"] < clean["outputs"]["speed_rad_s.final"] - 5.0
    assert leaking["outputs"]["speed_rad_s.min"] == clean["outputs"]["speed_rad_s.min"]


def test_diagnose_points_name_the_gap_of_each_logged_rig(tmp_path: Path) -> None:
    # a fleet of two logged presses: one as its model, one whose MR damper coil is on (a yield
    # force the model lacks); each point diagnoses one rig's log
    from hil_plant.campaign.run import run_serial

    scenario = {"duration_s": 4.0, "inputs": {"position_cmd_mm": {"kind": "chirp", "amplitude": 4.0,
                                                                  "f0_hz": 0.5, "f1_hz": 4.0}}}  # fmt: skip
    _write(tmp_path, scenario, "chirp.yaml")
    faults = str(ROOT / "configs" / "faults" / "mts_press_damper_yield_effect.yaml")
    for name, extra in (("clean", []), ("coil_on", ["--faults", faults])):
        argv = ["simulate", "mts_press", "--scenario", str(tmp_path / "chirp.yaml")]
        assert main([*argv, "--out", str(tmp_path / f"{name}.csv"), *extra]) == 0
    spec_data = {
        "config": "mts_press",
        "produce": "diagnose",
        "diagnose": {"held_out_fraction": 0.4},
        "axes": {"logs": [["clean.csv"], ["coil_on.csv"]]},
    }
    spec = load_spec(_write(tmp_path, spec_data))
    clean, coil_on = run_serial(spec, expand(spec))
    assert clean["error"] is None and coil_on["error"] is None, (clean["error"], coil_on["error"])
    assert clean["passed"] and clean["outputs"]["verdict"] == "no_gap"
    assert not coil_on["passed"] and coil_on["outputs"]["effect"] == "load_friction", coil_on
    assert coil_on["outputs"]["shrink_pct"] > 30.0
    assert coil_on["outputs"]["force_N.gap_before"] > clean["outputs"]["force_N.gap_before"]
