"""The screen and fit on a small fixed blind set from the truth simulator (its own formulations of
the effects, RK4 at 5 us, perturbed nominal parameters, noisy transducers), with asserted accuracy.

The runs are short (6 s fit, 4 s held out) to keep the test fast; ``hil-plant bench gap`` runs the
whole case set at full length."""

from __future__ import annotations

import pytest

from hil_plant.bench.gap_cases import CaseResult, blind_set, run_cases, summarise
from hil_plant.bench.gap_truth import TruthParams, reference_check
from hil_plant.cli import main
from hil_plant.gap.options import Options

FAST = Options(
    quiet=True, fit_budget_s=6.0, screen_budget_s=3.0, top_k=2, pair_from=0, max_nfev=10, workers=1
)


@pytest.fixture(scope="module")
def results() -> list[CaseResult]:
    seen: list[tuple[int, str]] = []
    found = run_cases(
        blind_set(),
        fit_s=6.0,
        held_s=4.0,
        workers=2,
        options=FAST,
        finished=lambda i, r: seen.append((i, r.case)),
    )
    # each case is reported once as it finishes, with its index (what `bench gap --out` keeps by)
    assert sorted(seen) == [(i, r.case) for i, r in enumerate(found)]
    return found


def test_no_false_alarm_on_the_clean_rig(results: list[CaseResult]) -> None:
    clean = [r for r in results if not r.hidden]
    assert clean and all(r.verdict == "no_gap" for r in clean), [
        (r.case, r.verdict, r.ranking) for r in clean
    ]


def test_an_effect_outside_the_library_is_unexplained(results: list[CaseResult]) -> None:
    outside = [r for r in results if r.hidden == ["spool_travel_stop"]]
    assert outside and outside[0].detectable
    assert outside[0].verdict == "unexplained", outside[0].ranking


def test_hidden_single_effects_are_named_first(results: list[CaseResult]) -> None:
    singles = [r for r in results if len(r.hidden) == 1 and r.hidden != ["spool_travel_stop"]]
    assert all(not r.error for r in singles), [r.error for r in singles]
    summary = summarise(results)
    # every hidden effect here is well above the detectability threshold
    assert all(r.detectable for r in singles)
    assert summary["top1_above_threshold"] == 1.0, [(r.case, r.verdict, r.ranking) for r in singles]
    assert summary["false_alarm_rate"] == 0.0


def test_the_fix_closes_most_of_what_the_oracle_closes(results: list[CaseResult]) -> None:
    closures = [r.closure_vs_oracle for r in results if r.closure_vs_oracle is not None]
    assert closures and min(closures) > 0.7


def test_the_truth_integrator_agrees_with_radau() -> None:
    check = reference_check(TruthParams(overlap_mA=1.0, lugre_excess_Nm=2.0), duration_s=0.06)
    assert check["success"]
    rk4, radau = check["rk4"], check["radau"]
    for index, scale in ((3, 1e5), (4, 1e5), (5, 1.0), (7, 1e5)):  # Pmi, Pmo (bar), speed, Ppp (bar)
        assert abs(rk4[:, index] - radau[:, index]).max() / scale < 0.05


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--cases", "0"], "--cases"),
        (["--workers", "0"], "--workers"),
        (["--family", "tractor"], "--family"),
        (["--duration", "5"], "unrecognized arguments: --duration"),  # a loop benchmark's option
    ],
)
def test_bench_gap_refuses_options_that_make_no_sense(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    try:
        status = main(["bench", "gap", *args])
    except SystemExit as exit_:  # argparse's own refusals
        status = int(exit_.code or 0)
    err = capsys.readouterr().err
    assert status == 2 and message in err and "Traceback" not in err


def test_every_case_family_is_there_and_its_cases_are_distinct() -> None:
    from hil_plant.bench.gap_cases import FAMILIES, family_cases
    from hil_plant.gap.effects import EFFECT_IDS

    everything = family_cases("all")
    assert {c.family for c in everything} == set(FAMILIES)
    assert len({(c.family, c.name, c.seed) for c in everything}) == len(everything)
    starts = family_cases("hst_starts")
    assert {c.start for c in starts} == {"rest", "moving"}  # logs that start anywhere
    assert any(not c.hidden for c in starts)  # clean rigs from rest: a false alarm there counts
    cylinder = family_cases("cylinder")
    assert all(h.effect_id in EFFECT_IDS for c in cylinder for h in c.hidden)
    assert sum(not c.hidden for c in cylinder) >= 5
    # a model-form difference outside the library beside a library effect
    mixed = [c for c in family_cases("hst_model_form") if len(c.hidden) == 2]
    assert mixed and all(c.hidden[0].effect_id not in EFFECT_IDS for c in mixed)
    assert all(c.hidden[1].effect_id in EFFECT_IDS for c in mixed)
