"""Runs that start anywhere: at the drive enable (the shaft still, the current already commanded),
mid-motion, settled. The diagnosis starts each run where its first samples say, so a clean rig is
``no_gap`` however its logs start, and an effect in a log that starts from rest is still named.

Short runs from the truth simulator (5 s fit, 3 s held out)."""

from __future__ import annotations

import numpy as np
import pytest

from hil_plant.bench.gap_cases import Case, CaseResult, Hidden, run_cases
from hil_plant.bench.gap_truth import TruthParams, simulate_truth
from hil_plant.gap.diagnosis import Options

# one candidate fitted, no pairs: what is asked here is whether the run's start is understood
FAST = Options(
    quiet=True,
    fit_budget_s=4.0,
    screen_budget_s=2.0,
    top_k=1,
    pair_from=0,
    second_from=0,
    max_nfev=8,
    workers=1,
)
CASES = [
    Case("none/rest", (), 11, "rest"),
    Case("none/moving", (), 11, "moving"),
    Case("valve_dead_band@1/rest", (Hidden("valve_dead_band", 1.0),), 12, "rest"),
]


@pytest.fixture(scope="module")
def results() -> dict[str, CaseResult]:
    return {r.case: r for r in run_cases(CASES, fit_s=5.0, held_s=3.0, workers=2, options=FAST)}


def test_the_truth_starts_where_it_is_told() -> None:
    n = 2000
    current = np.full(n + 2, 5.0)
    rpl = np.full(n + 2, 5e9)
    params = TruthParams()
    rest = simulate_truth(params, current, rpl, 0.01, seed=0, start="rest")
    moving = simulate_truth(params, current, rpl, 0.01, seed=0, start="moving")
    settled = simulate_truth(params, current, rpl, 0.01, seed=0)
    speed = 5
    assert rest[0, speed] == 0.0 and rest[-1, speed] > 0.5  # accelerating from standstill
    # mid-motion: on its way from the speed of a lower current to that of this one
    assert 0.5 < moving[0, speed] < settled[0, speed] - 0.5
    assert abs(settled[-1, speed] - settled[0, speed]) < 0.05
    with pytest.raises(ValueError, match="start must be one of"):
        simulate_truth(params, current, rpl, 0.01, seed=0, start="anywhere")


@pytest.mark.parametrize("case", ["none/rest", "none/moving"])
def test_a_clean_rig_has_no_gap_however_its_logs_start(results: dict[str, CaseResult], case: str) -> None:
    r = results[case]
    assert not r.error, r.error
    # started at the steady state of its first input instead, the rest case showed 1-2 % on every
    # signal and came out unexplained
    assert r.verdict == "no_gap", (r.verdict, r.ranking, r.gap_nominal)


def test_an_effect_in_a_log_that_starts_from_rest_is_named(results: dict[str, CaseResult]) -> None:
    r = results["valve_dead_band@1/rest"]
    assert not r.error, r.error
    assert r.verdict == "explained" and r.top1, (r.verdict, r.ranking)
