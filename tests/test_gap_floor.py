"""A log whose model error lives in one regime, with an effect in another: a make-up valve holds
the pump line at a charge pressure in reverse rotation, where the library's linear loading valve
pulls it below atmosphere (no library effect is that), and the valve has a dead band.

The nominal re-fit chases both (the flow gain takes up part of the dead band, the pump's
displacement and friction part of the make-up valve) and makes the held-out data worse on some
signal: it must not become the baseline there. The dead band must still be named, and the report
must say where the gap that no effect explains lives. Both logs start at the drive enable (the
shaft still, the current already commanded). Short runs from the truth simulator (5 s fit,
3 s held out)."""

from __future__ import annotations

import pytest
from gap_quick import QUICK

from hil_plant.bench.gap_cases import Case, Hidden, case_runs
from hil_plant.gap.diagnosis import diagnose
from hil_plant.gap.plants import gap_plant
from hil_plant.gap.result import Diagnosis
from hil_plant.rigs.hst.equations import HstParams

FAST = QUICK
# both logs start from rest, at the drive enable: the effect must be named however the run starts
CASE = Case("makeup+dead_band", (Hidden("pump_line_makeup", 3.0), Hidden("valve_dead_band", 0.5)), 41, "rest")


@pytest.fixture(scope="module")
def diagnosis() -> Diagnosis:
    return diagnose(gap_plant("hst"), HstParams(), list(case_runs(CASE, 5.0, 3.0)), FAST)


def test_a_refit_that_makes_the_held_out_data_worse_is_not_the_baseline(diagnosis: Diagnosis) -> None:
    d = diagnosis
    config, refit, baseline = (d.refit_held_out[k] for k in ("config", "refit", "baseline"))
    # the re-fit as fitted grows some signal's held-out gap beyond its noise floor ...
    assert any(refit[s] - config[s] > d.floors[s] for s in d.signals), (config, refit)
    # ... so not all of it is kept, and what is kept grows none
    assert d.refit_kept in ("some", "none")
    assert all(baseline[s] - config[s] <= d.floors[s] for s in d.signals), (config, baseline)
    refused = [m for m in d.refit_moves if not m.kept]
    assert refused and all("grows" in m.why or "does not lower" in m.why for m in refused)
    for m in d.refit_moves:
        assert d.nominal_refit[m.name] == (m.fitted if m.kept else m.config)
    assert d.gap_nominal_refit == baseline


def test_the_effect_in_another_regime_is_named_and_the_unexplained_regime_said(diagnosis: Diagnosis) -> None:
    d = diagnosis
    assert d.verdict == "explained" and d.ranking[0].effects == ("valve_dead_band",)
    # the gap left where no library effect acts: the pump line, in the make-up valve's regime
    floor = [c for c in d.model_floor if not c["explanation_acts"]]
    assert floor and floor[0]["signal"] == "p_pump_bar"
    assert floor[0]["excess_left"] > FAST.no_gap_excess
    data = d.to_json()
    assert data["model_form_floor"][0]["signal"] == "p_pump_bar"
    assert {p["name"] for p in data["refit"]["params"]} == set(d.refit_fitted)
