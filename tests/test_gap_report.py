"""The diagnosis report leads with the answer: the verdict and what remains above each signal's
noise floor, one table per signal, a line where the re-fit made a signal worse and why, regime
shares that add up, and NRMSE named wherever a gap is printed. Built from a diagnosis result made
by hand (``gap_report_case``), so no fit runs."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest
from gap_report_case import FIT_BEFORE, FLOORS, GAP_BEFORE, GAP_EFFECT, GAP_REFIT, tiny_diagnosis

from hil_plant.gap.metrics import excess
from hil_plant.gap.regimes import PARTITION_ORDER, REGIMES, exclusive_regimes
from hil_plant.gap.report import write_report
from hil_plant.gap.result import Diagnosis
from hil_plant.subcommands.diagnose import _summary


def _report(diagnosis: Diagnosis, folder: Path) -> str:
    write_report(diagnosis, folder)
    return (folder / "report.md").read_text(encoding="utf-8")


def _pct(value: float) -> str:
    return f"{100 * value:.2f} %"


def test_the_report_leads_with_the_verdict_and_what_remains_above_the_noise_floor(tmp_path: Path) -> None:
    markdown = _report(tiny_diagnosis(), tmp_path)
    title, verdict, story, heading, remaining = markdown.split("\n\n")[:5]
    assert title == "# Sim-to-real gap diagnosis: mts_press"
    assert verdict == "**Verdict: explained.**"
    # one story, in the words the terminal prints: the explanation, its size, what it closes
    told = story.splitlines()
    assert told[0].startswith("- the explanation: load_friction (")
    assert any(
        line.startswith("- closes ") and "of the held-out gap above the noise floor" in line for line in told
    )
    assert heading == "What remains above the noise floor (held-out):"
    lines = remaining.splitlines()
    assert len(lines) == 2
    for line, s in zip(lines, ("position_mm", "force_N"), strict=True):
        above = excess(GAP_EFFECT[s], FLOORS[s])
        assert line == (
            f"- {s}: {_pct(GAP_EFFECT[s])} NRMSE against a noise floor of {_pct(FLOORS[s])} NRMSE: "
            f"{_pct(above)} NRMSE above it, {GAP_EFFECT[s] / FLOORS[s]:.1f}x the floor"
        )
    # the force stays about 4x its noise floor: the verdict says so, not just "explained"
    assert "force_N: 6.68 % NRMSE" in remaining and "4.2x the floor" in remaining


def test_one_table_per_signal_before_refit_effect_and_floor(tmp_path: Path) -> None:
    markdown = _report(tiny_diagnosis(), tmp_path)
    for s in ("position_mm", "force_N"):
        section = markdown.split(f"### {s}\n\n", 1)[1].split("\n\n", 1)[0].splitlines()
        assert section[0] == "| model | held-out NRMSE | above the noise floor, NRMSE |"
        assert section[2:] == [
            f"| config model | {_pct(GAP_BEFORE[s])} | {_pct(excess(GAP_BEFORE[s], FLOORS[s]))} |",
            f"| after the nominal re-fit | {_pct(GAP_REFIT[s])} | {_pct(excess(GAP_REFIT[s], FLOORS[s]))} |",
            f"| with load_friction | {_pct(GAP_EFFECT[s])} | {_pct(excess(GAP_EFFECT[s], FLOORS[s]))} |",
            f"| noise floor | {_pct(FLOORS[s])} | - |",
        ]


def test_a_refit_that_makes_a_signal_worse_says_so_and_why(tmp_path: Path) -> None:
    markdown = _report(tiny_diagnosis(), tmp_path)
    worse = [line for line in markdown.splitlines() if line.startswith("The nominal re-fit makes")]
    # only the displacement got worse (1.61 -> 1.88 %); the force got better
    assert len(worse) == 1
    (line,) = worse
    assert line.startswith(
        "The nominal re-fit makes position_mm worse on the held-out data (1.61 % -> 1.88 % NRMSE)."
    )
    assert (
        "fitted on 8.0 s of fit windows (never on the held-out data) and judged on the held-out data" in line
    )
    # on the fit windows it got worse too, while the force improved a lot: a trade between signals
    assert (
        "On the fit windows position_mm went 1.50 % -> 1.71 % NRMSE, while force_N 27.00 % -> 18.10 %" in line
    )
    assert "traded some of position_mm" in line


def test_a_refit_better_on_the_fit_windows_and_worse_held_out_names_what_it_moved(tmp_path: Path) -> None:
    diagnosis = tiny_diagnosis()
    diagnosis.gap_fit_refit = {**diagnosis.gap_fit_refit, "position_mm": 0.9 * FIT_BEFORE["position_mm"]}
    markdown = _report(diagnosis, tmp_path)
    (line,) = [line for line in markdown.splitlines() if line.startswith("The nominal re-fit makes")]
    assert "On the fit windows position_mm went 1.50 % -> 1.35 % NRMSE: what the re-fit learnt there" in line
    assert "does not carry over to the held-out data" in line
    assert "most of all damping_Ns_m (4551 -> 2.452e+04, x5.39)" in line
    assert "- `damping_Ns_m` = 24518 (config 4551.41)" in markdown


def test_regime_time_shares_add_up_and_the_overlap_is_said(tmp_path: Path) -> None:
    diagnosis = tiny_diagnosis()
    markdown = _report(diagnosis, tmp_path)
    overlapping = 100 * sum(diagnosis.regime_time.values())
    assert overlapping > 100.5
    assert f"add up to {overlapping:.1f} %" in markdown
    assert (
        f"the first it carries of {', '.join(PARTITION_ORDER)}: time shares that add up to 100 %" in markdown
    )
    header = (
        "| signal | regime | share of time | share of time, as tagged | share of squared gap "
        "| NRMSE in regime |"
    )
    table = markdown.split(header + "\n", 1)[1].split("\n\n", 1)[0].splitlines()[1:]
    for s in diagnosis.signals:
        rows = [row.split(" | ") for row in table if row.startswith(f"| {s} |")]
        assert sum(float(row[2].rstrip(" %")) for row in rows) == pytest.approx(100.0, abs=0.15)
        assert sum(float(row[4].rstrip(" %")) for row in rows) == pytest.approx(100.0, abs=0.15)


def test_every_gap_printed_is_named_nrmse(tmp_path: Path) -> None:
    markdown = _report(tiny_diagnosis(), tmp_path)
    gaps = {_pct(v) for table in (GAP_BEFORE, GAP_REFIT, GAP_EFFECT, FLOORS) for v in table.values()}
    for block in markdown.split("\n\n"):
        rows = block.splitlines()
        if rows and rows[0].startswith("|"):
            # a table: a gap figure in a row needs NRMSE in the table's header
            if "NRMSE" not in rows[0]:
                assert not any(g in row for row in rows for g in gaps), rows[0]
            continue
        for line in rows:
            for g in gaps:
                for match in re.finditer(re.escape(g), line):
                    rest = line[match.end() :]
                    assert rest.startswith(" NRMSE") or re.match(r" -> [0-9.]+ % NRMSE", rest), line
    data = {
        "verdict": "explained",
        "gap_before": GAP_BEFORE,
        "gap_nominal_refit": GAP_REFIT,
        "ranking": [
            {
                "effect": "load_friction",
                "gap_after": GAP_EFFECT,
                "shrink_pct": 65.4,
                "closed_excess_pct": 66.3,
            }
        ],
        "indistinguishable": [],
    }
    lines = _summary(data)
    assert lines[0] == "  position_mm: gap 1.61 % NRMSE, after nominal re-fit 1.88 % NRMSE"
    assert lines[2] == (
        "  1. load_friction: position_mm 1.86 % NRMSE, force_N 6.68 % NRMSE (closes 66.3 % of the excess "
        "above the noise floor)"
    )


def test_the_terminal_and_the_report_tell_one_story_in_the_same_numbers(tmp_path: Path) -> None:
    from hil_plant.gap.story import story_lines, tell

    diagnosis = tiny_diagnosis()
    told = story_lines(tell(diagnosis))
    markdown = _report(diagnosis, tmp_path)
    verdict, story = markdown.split("\n\n")[1:3]
    assert verdict == f"**{told[0][0].upper()}{told[0][1:]}.**"
    assert story.splitlines() == [f"- {line}" for line in told[1:]]
    # the figure the report leads with is the explanation's, the one the ranking table gives it
    best = next(e for e in diagnosis.ranking if e.qualifies)
    assert f"closes {best.closed_excess_pct:.1f} % of the held-out gap above the noise floor" in story


def test_readings_not_compared_are_listed_under_the_verdict(tmp_path: Path) -> None:
    why = "no column 'force_N'; if 'load_force' holds it, name that column 'force_N' in run.csv"
    diagnosis = dataclasses.replace(tiny_diagnosis(), not_compared={"force_N": why})
    markdown = _report(diagnosis, tmp_path)
    assert f"- not compared: force_N: {why}" in markdown.split("## ")[0]


def test_the_exclusive_partition_gives_each_sample_the_first_regime_it_carries() -> None:
    rng = np.random.default_rng(3)
    tags = {regime: rng.random(500) < 0.3 for regime in REGIMES}
    partition = exclusive_regimes(tags)
    stacked = np.stack([partition[r] for r in REGIMES])
    tagged = np.stack([tags[r] for r in REGIMES]).any(axis=0)
    assert np.array_equal(stacked.sum(axis=0), tagged.astype(int))  # one regime where any was tagged
    for k in np.flatnonzero(tagged)[:50]:
        first = next(r for r in PARTITION_ORDER if tags[r][k])
        assert partition[first][k]


def test_a_partial_explanation_names_where_the_remainder_lives_and_the_refit_says_what_it_kept(
    tmp_path: Path,
) -> None:
    from hil_plant.gap.baseline import Move

    diagnosis = tiny_diagnosis()
    best = diagnosis.ranking[0]
    best.qualifies, best.partly = False, True
    best.closed_where_acts_pct = 92.0
    best.acts_in = [("force_N", "reversal")]
    diagnosis.verdict = "partly_explained"
    diagnosis.model_floor = [
        {
            "signal": "force_N",
            "regime": "dynamic",
            "time_share": 0.38,
            "excess_baseline": 0.05,
            "excess_left": 0.048,
            "share_of_remainder": 0.9,
            "explanation_acts": False,
        }
    ]
    diagnosis.refit_kept = "some"
    diagnosis.refit_moves = [
        Move("damping_Ns_m", 4551.41, 24518.0, True, "alone it lowers the held-out error"),
        Move("stiffness_N_m", 1.0e6, 1.5e6, False, "alone it grows position_mm 1.61 -> 2.40 % NRMSE"),
    ]
    diagnosis.refit_held_out = {"config": GAP_BEFORE, "refit": GAP_REFIT, "baseline": GAP_REFIT}
    markdown = _report(diagnosis, tmp_path)
    verdict, head = markdown.split("\n\n")[1:3]
    assert verdict == "**Verdict: partly explained.**"
    assert head.startswith("- the explanation: load_friction")
    assert "closes 92.0 % of the held-out gap above the noise floor where it acts" in head
    assert "where no library effect explains it: force_N in dynamic" in head
    assert (
        "- force_N in dynamic (38.0 % of the held-out time): 4.80 % NRMSE above the noise floor "
        "(baseline 5.00 % NRMSE), 90 % of what is left: load_friction does not act here, and no other "
        "library effect explains it" in markdown
    )
    assert "## The model-form floor" in markdown
    assert "| force_N | dynamic | 38.0 % | 5.00 % | 4.80 % | 90 % | no |" in markdown
    assert "The re-fit is kept in part." in markdown
    assert "| `stiffness_N_m` | 1e+06 | 1.5e+06 | +50.0 % | no | alone it grows position_mm" in markdown
    assert "| with load_friction (explains its part) |" in markdown
    data = json.loads((tmp_path / "diagnosis.json").read_text())
    assert data["verdict"] == "partly_explained"
    assert data["refit"]["kept"] == "some"
    assert [p["kept"] for p in data["refit"]["params"]] == [True, False]
    assert data["model_form_floor"][0]["regime"] == "dynamic"
    assert data["ranking"][0]["partly"] and data["ranking"][0]["acts_in"] == [["force_N", "reversal"]]
    lines = _summary(data)
    assert "  nominal re-fit refused for stiffness_N_m: it grew the held-out error beyond the noise" in lines
    # the terminal tells the floor as the story's remainder, in the report's numbers
    from hil_plant.gap.story import story_lines, tell

    told = story_lines(tell(diagnosis))
    assert (
        "leaves: force_N in dynamic: 4.80 % NRMSE above the noise floor, where it does not act "
        "(baseline 5.00 % NRMSE)" in told
    )
    # every gap printed says NRMSE
    assert "position_mm 1.61 % NRMSE -> 1.88 % NRMSE -> 1.88 % NRMSE" in markdown
