"""Where nothing explains the gap, the diagnosis still says which physics: the effect that closes
much of it is named most likely, in a form the library does not have, with what its own entry
closes and leaves where; an effect whose size is its null adds nothing, and what its entry closes is
told as the nominal re-fit's. The terminal, the report and diagnosis.json carry the same figures.

The stories are told of the hand-built diagnosis of ``gap_report_case`` (no fit runs), then of
short truth-simulator logs diagnosed end to end: a leak that grows with the square of the pressure
drop (worn clearances that open under pressure: a law no form of the library's linear leakage
factor has), and a jammed spool's travel stop (no effect of the library)."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import pytest
from gap_quick import QUICK
from gap_report_case import FLOORS, GAP_BEFORE, GAP_EFFECT, tiny_diagnosis

from hil_plant.bench.gap_cases import Case, Hidden, case_runs
from hil_plant.gap.diagnosis import diagnose
from hil_plant.gap.metrics import combined_gap, excess
from hil_plant.gap.plants import gap_plant
from hil_plant.gap.rank import LeftCell, Likely
from hil_plant.gap.report import write_report
from hil_plant.gap.result import Diagnosis
from hil_plant.gap.story import story_lines, tell
from hil_plant.rigs.hst.equations import HstParams
from hil_plant.subcommands.diagnose import told


def _unexplained(likely: Likely | None) -> Diagnosis:
    diagnosis = tiny_diagnosis()
    best = diagnosis.ranking[0]
    best.qualifies = False
    diagnosis.verdict = "unexplained"
    diagnosis.likely = likely
    return diagnosis


def _likely(diagnosis: Diagnosis) -> Likely:
    best = diagnosis.ranking[0]
    return Likely(
        best.name,
        best.closed_excess_pct,
        100.0 - best.closed_excess_pct,
        [LeftCell("force_N", "dynamic", 0.048, 0.9), LeftCell("position_mm", "reversal", 0.012, 0.1)],
        None,
        best.closed_excess_pct,
    )


def _figures(line: str) -> list[str]:
    return re.findall(r"[0-9]+\.[0-9]+ %", line)


def test_the_most_likely_effect_is_said_with_what_it_closes_and_leaves_where(tmp_path: Path) -> None:
    diagnosis = _unexplained(None)
    diagnosis.likely = _likely(diagnosis)
    likely = diagnosis.likely
    lines = story_lines(tell(diagnosis))
    assert lines[0] == "verdict: unexplained"
    assert lines[1] == (
        "most likely load_friction, in a form the library does not have: it closes "
        f"{likely.closes_pct:.1f} % of the held-out gap above the noise floor, and leaves "
        f"{likely.leaves_pct:.1f} % in force_N in "
        "dynamic (4.80 % NRMSE above the noise floor), position_mm in reversal (1.20 % NRMSE above the "
        "noise floor)"
    )
    assert not any(line.startswith("nothing the library knows fits") for line in lines)
    # the report opens with the same story, and diagnosis.json holds the same figures
    write_report(diagnosis, tmp_path)
    markdown = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert f"- {lines[1]}" in markdown.split("\n\n")[2].splitlines()
    assert "(most likely, in a form the library does not have)" in markdown
    written = json.loads((tmp_path / "diagnosis.json").read_text(encoding="utf-8"))["likely"]
    assert written["effect"] == "load_friction"
    assert f"{written['closes_pct']:.1f} %" == _figures(lines[1])[0]
    assert f"{written['leaves_pct']:.1f} %" == _figures(lines[1])[1]
    assert [(c["signal"], c["regime"]) for c in written["leaves"]] == [
        ("force_N", "dynamic"),
        ("position_mm", "reversal"),
    ]


def test_nothing_fits_where_no_effect_closes_a_meaningful_share() -> None:
    lines = story_lines(tell(_unexplained(None)))
    assert lines[-1].startswith("nothing the library knows fits: ")
    assert not any("most likely" in line for line in lines)
    # with no candidate fitted at all, the same
    empty = dataclasses.replace(_unexplained(None), ranking=[])
    assert story_lines(tell(empty))[1:] == [lines[-1]]


def test_an_effect_at_its_null_adds_nothing_and_what_its_fit_closes_is_the_refits(tmp_path: Path) -> None:
    diagnosis = _unexplained(None)
    best = diagnosis.ranking[0]
    best.ci = {"gap_load_yield_N": (0.0, 2153.0)}  # its interval holds the null: no yield at all
    best.sized = False
    lines = story_lines(tell(diagnosis))
    config = combined_gap({s: excess(v, FLOORS[s]) for s, v in GAP_BEFORE.items()})
    after = combined_gap({s: excess(v, FLOORS[s]) for s, v in GAP_EFFECT.items()})
    refit = 100.0 * (config - after) / config
    said = next(line for line in lines if line.startswith("the re-fit of the nominal parameters"))
    assert said.startswith(
        f"the re-fit of the nominal parameters closes {refit:.1f} % of the config model's held-out gap above "
        "the noise floor; load_friction adds nothing: "
    )
    assert f"the {best.closed_excess_pct:.1f} % its fit closes beyond the baseline is its nominal" in said
    assert "gap_load_yield_N = 1185 N, not identified" in " ".join(lines)
    assert lines[-1].startswith("nothing the library knows fits: ")
    # never said as the effect's own closing
    assert not any(line.startswith("closes ") for line in lines)
    write_report(diagnosis, tmp_path)
    markdown = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert f"- {said}" in markdown
    assert "| no size |" in markdown and "(no size beyond its null" in markdown
    assert json.loads((tmp_path / "diagnosis.json").read_text())["ranking"][0]["size_beyond_null"] is False


def test_the_terminal_and_its_json_carry_the_same_figures() -> None:
    diagnosis = _unexplained(None)
    diagnosis.likely = _likely(diagnosis)
    summary, lines = told(diagnosis)
    assert lines[0] == "verdict: unexplained"
    assert lines[1].startswith("  most likely load_friction, in a form the library does not have")
    closes, leaves = _figures(lines[1])[:2]
    assert summary["likely"] == diagnosis.to_json()["likely"]
    assert f"{summary['likely']['closes_pct']:.1f} %" == closes
    assert f"{summary['likely']['leaves_pct']:.1f} %" == leaves
    assert json.dumps(summary)  # plain JSON


# end to end: a jammed spool's travel stop, outside the library --------------------------------

# one candidate fitted per stage, as the other end-to-end tests (``gap_quick``); short logs
STOP = Case("spool_travel_stop@1", (Hidden("spool_travel_stop", 1.0),), 21)


@pytest.fixture(scope="module")
def stopped() -> Diagnosis:
    return diagnose(gap_plant("hst"), HstParams(), list(case_runs(STOP, 5.0, 3.0)), QUICK)


def test_a_jammed_spool_is_not_said_to_be_any_effect_of_the_library(stopped: Diagnosis) -> None:
    d = stopped
    assert d.verdict == "unexplained"
    lines = story_lines(tell(d))
    if d.likely is None:
        assert lines[-1].startswith("nothing the library knows fits: ")
        assert not any("most likely" in line for line in lines)
        return
    # an effect that closes much of it is said, with its own entry's figures
    first = d.ranking[0]
    assert d.likely.effect == first.name and first.sized and not first.within_tolerance
    assert d.likely.closes_pct == first.closed_excess_pct >= 25.0
    assert [(c.signal, c.regime) for c in d.likely.leaves] == first.remainder_cells
    assert lines[1].startswith(f"most likely {first.name}, in a form the library does not have")


def test_the_terminal_and_diagnosis_json_agree_on_a_diagnosed_log(stopped: Diagnosis) -> None:
    summary, lines = told(stopped)
    data = stopped.to_json()
    assert summary["verdict"] == data["verdict"] == stopped.verdict
    assert summary["likely"] == data["likely"]
    ranked = [line for line in lines if re.match(r"  [0-9]\. ", line)]
    for line, entry in zip(ranked, data["ranking"], strict=False):
        assert f"(closes {entry['closed_excess_pct']:.1f} % of the excess" in line
        named = entry["qualifies"] or entry["partly"]
        assert ("no size beyond its null" in line) is (not entry["size_beyond_null"] and not named)


def test_an_explanation_whose_interval_reaches_its_null_stands_on_the_held_out_data() -> None:
    # the MR damper's load friction: its yield force's interval reaches zero beside its shapes, and
    # the held-out force gap still shrinks by two thirds
    diagnosis = tiny_diagnosis()
    best = diagnosis.ranking[0]
    best.ci = {"gap_load_yield_N": (0.0, 3248.8)}
    best.sized = False
    lines = story_lines(tell(diagnosis))
    assert lines[0] == "verdict: explained" and lines[1].startswith("the explanation: load_friction")
    assert "gap_load_yield_N = 1185 N, not identified" in " ".join(lines)
    assert not any("adds nothing" in line or "nothing the library knows" in line for line in lines)
    assert f"closes {best.closed_excess_pct:.1f} % of the held-out gap above the noise floor" in lines[3]
