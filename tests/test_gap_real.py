"""The real-data case: the MTS press pushing an MR damper at 1 A, diagnosed against the model
calibrated on the 0 A run, without being told the coil current (data/mts_mr_damper)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hil_plant.config import load_config
from hil_plant.gap.data import read_measured
from hil_plant.gap.diagnosis import diagnose
from hil_plant.gap.options import Options
from hil_plant.gap.plants import gap_plant
from hil_plant.gap.report import write_report
from hil_plant.gap.result import Diagnosis

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs/mts_press_mr_damper.yaml"
RUN_1A = ROOT / "data/mts_mr_damper/chirp_1A.csv.gz"
# a lighter budget than the command's defaults keeps the test to seconds; the command's figures
# (hil-plant diagnose configs/mts_press_mr_damper.yaml ...) are in the report
FAST = Options(fit_budget_s=8.0, screen_budget_s=5.0, top_k=2, pair_from=2, quiet=True)


def _diagnose(options: Options) -> Diagnosis:
    config = load_config(CONFIG)
    plant = gap_plant(config.rig.name)
    model = config.model
    run = read_measured(
        RUN_1A, model.input_names, config.initial_inputs, plant.required_inputs, model.output_names
    )
    return diagnose(plant, config.params, [run], options, str(CONFIG))


@pytest.fixture(scope="module")
def with_force() -> Diagnosis:
    return _diagnose(FAST)


def test_the_gap_is_in_the_force_channel(with_force: Diagnosis) -> None:
    d = with_force
    # the press's controller hides most of the damper from the displacement
    assert d.gap_before["force_N"] > 10 * d.gap_before["position_mm"]
    assert d.gap_before["position_mm"] < 0.03
    # a viscous re-fit leaves about a fifth of the force unexplained (README: 23.9 % for c v + f0)
    assert 0.15 < d.gap_nominal_refit["force_N"] < 0.26
    assert d.where[0]["signal"] == "force_N"
    # a friction-like force shows where the motion reverses: the gap is denser there than elsewhere
    reversal = next(w for w in d.where if w["signal"] == "force_N" and w["regime"] == "reversal")
    assert reversal["share_of_gap"] > 1.3 * reversal["time_share"]


def test_it_names_the_load_friction_and_shrinks_the_force_gap(with_force: Diagnosis) -> None:
    d = with_force
    assert d.verdict == "explained"
    best = d.ranking[0]
    assert best.effects == ("load_friction",)
    assert best.qualifies
    # README: a Bouc-Wen force fitted on the first 60 % leaves 8.0 % on the last 40 %
    assert best.held_out.per_signal["force_N"] < 0.10
    assert best.held_out.per_signal["force_N"] < 0.5 * d.gap_nominal_refit["force_N"]
    # it must not spoil the displacement
    assert best.held_out.per_signal["position_mm"] < d.gap_nominal_refit["position_mm"] + 0.002
    lo, hi = best.ci["gap_load_yield_N"]
    assert lo <= best.params["gap_load_yield_N"] <= hi


def test_the_report_is_written(with_force: Diagnosis, tmp_path: Path) -> None:
    paths = write_report(with_force, tmp_path)
    data = json.loads((tmp_path / "diagnosis.json").read_text())
    assert data["verdict"] == "explained"
    assert data["ranking"][0]["effect"] == "load_friction"
    assert set(data["ranking"][0]) >= {"effect", "params", "params_ci", "gap_after", "shrink_pct", "held_out"}
    assert {"signal", "regime", "t_start_s", "t_end_s", "share_of_gap"} <= set(data["where"][0])
    markdown = (tmp_path / "report.md").read_text()
    assert "load_friction" in markdown
    # the answer first, then one table per signal
    assert markdown.startswith(
        "# Sim-to-real gap diagnosis: mts_press\n\n**Verdict: explained.**\n\n"
        "- the explanation: load_friction"
    )
    assert "### position_mm\n" in markdown and "### force_N\n" in markdown
    # the re-fit makes the displacement worse on held-out data here (1.61 -> 1.88 % at the
    # command's budget): the report says so, with the fit windows' figures
    worse = with_force.gap_nominal_refit["position_mm"] > with_force.gap_before["position_mm"]
    assert ("The nominal re-fit makes position_mm worse" in markdown) == worse
    for signal, shares in data["by_regime_exclusive"].items():
        assert sum(r["time_fraction"] for r in shares.values()) == pytest.approx(1.0, abs=1e-6), signal
    assert sum(data["regime_time"].values()) > 1.0  # the tags overlap: why the partition is shown
    assert "data:image/png;base64," in (tmp_path / "report.html").read_text()
    assert paths["where.png" if "where.png" in paths else "where"].exists()


def test_displacement_alone_reveals_little(with_force: Diagnosis) -> None:
    d = _diagnose(Options(**{**FAST.__dict__, "exclude_signals": ("force_N",)}))
    assert d.signals == ["position_mm"]
    # what the displacement alone shows is a gap of about 2 %, and no effect closes half of it
    assert d.gap_nominal_refit["position_mm"] < 0.04
    assert d.verdict != "explained"
    best = d.ranking[0] if d.ranking else None
    if best is not None:
        assert best.closed_excess_pct < 50.0
