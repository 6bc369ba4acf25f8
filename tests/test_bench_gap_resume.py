"""``hil-plant bench gap --out DIR``: each finished case is kept as it finishes, and the same command
resumes there, running only the cases not yet finished. The diagnosis itself is replaced here by a
quick stand-in (the real cases take minutes each; ``test_bench_gap`` runs them): what is tested is
the folder's bookkeeping, with the real case set, summary and command line."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest

from hil_plant.bench import gap
from hil_plant.bench.gap_cases import Case, CaseResult
from hil_plant.cli import main


class BenchStoppedError(Exception):
    """Stands for a Ctrl-C in the middle of the benchmark."""


def stand_in(asked: list[list[str]], stop_after: int | None = None) -> Callable[..., list[CaseResult]]:
    def run_cases(
        cases: Sequence[Case],
        fit_s: float,
        held_s: float,
        workers: int,
        progress: Callable[[CaseResult], None] | None = None,
        scheduler: str | None = None,
        finished: Callable[[int, CaseResult], None] | None = None,
    ) -> list[CaseResult]:
        asked.append([case.name for case in cases])
        results = []
        for index, case in enumerate(cases):
            if stop_after is not None and index == stop_after:
                raise BenchStoppedError
            result = CaseResult(
                case=case.name, hidden=[h.effect_id for h in case.hidden],
                levels=[h.level for h in case.hidden],
                verdict="no_gap" if not case.hidden else "explained",
                ranking=[case.hidden[0].effect_id] if case.hidden else [],
                top1=True if case.hidden else None, top1_strict=True if case.hidden else None,
                top3=True if case.hidden else None, pair_found=None,
                false_alarm=False if not case.hidden else None,
                effect_size=0.05 if case.hidden else 0.0, detectable=bool(case.hidden),
                wall_s=float(case.seed),
            )  # fmt: skip
            if finished:
                finished(index, result)
            if progress:
                progress(result)
            results.append(result)
        return results

    return run_cases


def bench_args(out: Path, cases: int = 5, seed: int = 0) -> argparse.Namespace:
    return argparse.Namespace(
        family="hst", cases=cases, seed=seed, workers=1, scheduler=None, json=None, out=str(out)
    )


def test_a_stopped_benchmark_resumes_with_only_the_cases_not_finished(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "bench"
    asked: list[list[str]] = []
    monkeypatch.setattr(gap, "run_cases", stand_in(asked, stop_after=2))
    with pytest.raises(BenchStoppedError):
        gap.run_gap_bench(bench_args(out))
    assert sorted(path.name for path in (out / "cases").iterdir()) == ["000.json", "001.json"]
    all_cases = asked[0]
    monkeypatch.setattr(gap, "run_cases", stand_in(asked))
    summary = gap.run_gap_bench(bench_args(out))
    assert asked[1] == all_cases[2:]  # only what was not finished
    assert "resumed 2 finished cases" in capsys.readouterr().out
    assert sorted(path.name for path in (out / "cases").iterdir()) == [f"{i:03d}.json" for i in range(5)]
    assert [json.loads((out / "cases" / f"{i:03d}.json").read_text())["case"] for i in range(5)] == all_cases
    # the summary is the same as a run of all five at once
    fresh: list[list[str]] = []
    monkeypatch.setattr(gap, "run_cases", stand_in(fresh))
    whole = gap.run_gap_bench(bench_args(tmp_path / "whole"))
    for key in ("top1_above_threshold", "false_alarm_rate", "clean_cases", "single_above_threshold"):
        assert summary[key] == whole[key]
    # a third run has nothing left to do
    monkeypatch.setattr(gap, "run_cases", stand_in(asked))
    gap.run_gap_bench(bench_args(out))
    assert asked[2] == []


def test_a_folder_of_another_case_set_or_of_something_else_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "bench"
    asked: list[list[str]] = []
    monkeypatch.setattr(gap, "run_cases", stand_in(asked))
    gap.run_gap_bench(bench_args(out, cases=3))
    before = {path.name: path.read_text() for path in (out / "cases").iterdir()}
    capsys.readouterr()
    status = main(["bench", "gap", "--family", "hst", "--cases", "4", "--out", str(out)])
    err = capsys.readouterr().err
    assert (
        status == 2 and err.startswith(f"error: {out / 'bench.json'}: made with ") and "Traceback" not in err
    )
    # nothing lost
    assert {path.name: path.read_text() for path in (out / "cases").iterdir()} == before
    other = tmp_path / "notes"
    other.mkdir()
    (other / "todo.txt").write_text("mine\n")
    status = main(["bench", "gap", "--family", "hst", "--cases", "3", "--out", str(other)])
    err = capsys.readouterr().err
    assert status == 2 and "not empty and not a gap benchmark's folder" in err
    assert (other / "todo.txt").read_text() == "mine\n"
    # a kept result that is not this case set's
    (out / "cases" / "000.json").write_text(json.dumps({**json.loads(before["000.json"]), "case": "other"}))
    status = main(["bench", "gap", "--family", "hst", "--cases", "3", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and "holds case 'other'" in err
    assert len(asked) == 1  # no case ran in any of the refused commands


def test_a_case_that_raised_is_run_again(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "bench"
    asked: list[list[str]] = []
    monkeypatch.setattr(gap, "run_cases", stand_in(asked))
    gap.run_gap_bench(bench_args(out, cases=3))
    path = out / "cases" / "001.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), "error": "MemoryError: out of memory"}))
    gap.run_gap_bench(bench_args(out, cases=3))
    assert asked[1] == [asked[0][1]]
    assert json.loads(path.read_text())["error"] == ""
