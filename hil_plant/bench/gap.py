"""``hil-plant bench gap``: the blind benchmark of the sim-to-real gap diagnosis.

Cases come from the truth simulator (``hil_plant.bench.gap_truth``: other formulations of every effect,
explicit RK4 at 5 us, perturbed nominal parameters, noisy quantised transducers); the diagnosis sees
only their logs. Prints one line per case and a summary table, and returns the figures that
``hil-plant bench`` prints as JSON on the last line: top-1 and top-3 accuracy on single-effect cases
above the detectability threshold, the false-alarm rate on clean rigs, the pairs found, the median
parameter recovery error and the median gap closure relative to the oracle.

Each hst case has a 16 s fit run and a 9.6 s held-out run (``FIT_RUN_S``, ``HELD_OUT_RUN_S``), each
cylinder case a 12 s and an 8 s one (``gap_cases_cylinder``): the case set is defined with them, so
they are not options. Options of ``hil-plant bench gap``::

    --family F     the case family (``gap_cases.FAMILIES``: hst, hst_starts, hst_model_form,
                   cylinder, hst_forms, cylinder_forms, and hst_laws, cylinder_laws: each effect
                   in laws the library was not written in, their parameters drawn per case), or
                   all of them (default); each is scored on its own too
    --cases N      run every k-th case of the family so that about N are run (default: all)
    --seed K       seed of the case set (default 0)
    --workers W    cases run at once, processes (default 2)
    --scheduler A  the cases as tasks on the Dask cluster at A (tcp://host:8786), not a fork pool;
                   same figures: each case is independent and the summary reads them in order
    --json FILE    also write the summary and every case's result to FILE
    --out DIR      keep each finished case's result in DIR/cases/ as it finishes; the same command
                   resumes there and runs only the cases not yet finished (a folder made with
                   another family, seed or case count is refused; a case that raised is run
                   again). The results belong to the code that computed them: a folder is for
                   one version of hil_plant.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hil_plant.bench.gap_cases import (
    CYLINDER_FAMILIES,
    FAMILIES,
    Case,
    CaseResult,
    family_cases,
    run_cases,
    summarise,
    summarise_families,
)
from hil_plant.bench.gap_cases_cylinder import FIT_RUN_S as CYLINDER_FIT_RUN_S
from hil_plant.bench.gap_cases_cylinder import HELD_OUT_RUN_S as CYLINDER_HELD_OUT_RUN_S
from hil_plant.errors import ConfigError

FIT_RUN_S = 16.0
HELD_OUT_RUN_S = 0.6 * FIT_RUN_S


def _family_lengths(family: str, fit_s: float, held_s: float) -> tuple[float, float]:
    """(fit run, held-out run) in seconds of a family's cases: the hst's and the cylinder's differ."""
    if family in CYLINDER_FAMILIES:
        return CYLINDER_FIT_RUN_S, CYLINDER_HELD_OUT_RUN_S
    return fit_s, held_s


def _run_lengths(cases: Sequence[Case], fit_s: float, held_s: float) -> str:
    """What the header says of the runs' lengths."""
    said = []
    if any(c.family not in CYLINDER_FAMILIES for c in cases):
        said.append(f"fit run {fit_s:g} s, held-out run {held_s:g} s")
    if any(c.family in CYLINDER_FAMILIES for c in cases):
        said.append(f"cylinder fit run {CYLINDER_FIT_RUN_S:g} s, held-out run {CYLINDER_HELD_OUT_RUN_S:g} s")
    return "; ".join(said)


def run_gap_bench(args: argparse.Namespace) -> dict[str, Any]:
    """Run the blind benchmark (module docstring) and return its figures."""
    fit_s = FIT_RUN_S
    held_s = HELD_OUT_RUN_S
    wanted = getattr(args, "cases", None)
    workers = getattr(args, "workers", 2)
    if wanted is not None and wanted < 1:
        raise ConfigError("--cases", f"must be at least 1, got {wanted}")
    if workers < 1:
        raise ConfigError("--workers", f"must be at least 1, got {workers}")
    family = getattr(args, "family", "all") or "all"
    if family != "all" and family not in FAMILIES:
        raise ConfigError("--family", f"must be all or one of {', '.join(FAMILIES)}, got {family!r}")
    cases = family_cases(family, int(getattr(args, "seed", 0)))
    if wanted:
        step = max(1, len(cases) // int(wanted))
        cases = cases[::step][: int(wanted)]
    out = getattr(args, "out", None)
    kept: dict[int, CaseResult] = {}
    if out:  # a folder that is refused is refused before anything is said or run
        settings = {"family": family, "seed": int(getattr(args, "seed", 0)), "cases": wanted}
        kept = resume_folder(Path(out), settings, [case.name for case in cases])
    started = time.perf_counter()
    sys.stdout.write(f"gap benchmark: {len(cases)} cases, {_run_lengths(cases, fit_s, held_s)}\n")
    if kept:
        sys.stdout.write(f"  resumed {len(kept)} finished cases from {out}\n")

    def show(result: CaseResult) -> None:
        flag = {True: "hit", False: "miss", None: "-"}[result.top1 if result.hidden else result.false_alarm]
        if not result.hidden:
            flag = (
                "false alarm" if result.false_alarm else "clean" if result.verdict == "no_gap" else "gap said"
            )
        first = result.ranking[0] if result.ranking else "-"
        sys.stdout.write(
            f"  {result.case:<44} {result.verdict:<11} size {100 * result.effect_size:6.2f} %  "
            f"first {first:<36} {flag:<11} {result.wall_s:5.0f} s {result.error}\n"
        )
        sys.stdout.flush()

    scheduler = getattr(args, "scheduler", None)
    todo = [(index, case) for index, case in enumerate(cases) if index not in kept]

    def keep(position: int, result: CaseResult) -> None:
        if out:
            write_case(Path(out), todo[position][0], result)

    fresh = run_cases(
        [case for _, case in todo], fit_s, held_s, workers, show, scheduler=scheduler, finished=keep
    )
    by_index = {**kept, **{index: result for (index, _), result in zip(todo, fresh, strict=True)}}
    results = [by_index[index] for index in range(len(cases))]
    summary = summarise(results)
    summary["family"] = family
    families = summarise_families(results)
    summary["families"] = families
    for name, figures in families.items():
        figures["fit_run_s"], figures["held_out_run_s"] = _family_lengths(name, fit_s, held_s)
    # one figure where every case shares it, else null: each family says its own
    lengths = {_family_lengths(c.family, fit_s, held_s) for c in cases}
    shared = next(iter(lengths)) if len(lengths) == 1 else (None, None)
    summary["fit_run_s"], summary["held_out_run_s"] = shared
    summary["wall_s"] = round(time.perf_counter() - started, 1)
    summary["engine"] = scheduler if scheduler else f"fork pool of {workers}"
    for effect_id, item in summary["per_effect"].items():
        sizes = ", ".join(f"{100 * x:.2f}" for x in item["sizes"])
        sys.stdout.write(
            f"  {effect_id:<24} top-1 {item['top1']}/{item['cases']}  top-3 {item['top3']}/{item['cases']}"
            f"  sizes {sizes} %\n"
        )
    sys.stdout.write(
        "top-1 {t1} (strict {t1s}, {vis} where the effect survives the nominal re-fit), top-3 {t3} on {n} "
        "single-effect cases above {thr:g} % NRMSE; "
        "false alarms {fa} of {nc} clean (no_gap {ng}); pairs found {pf}; parameter error median {pe}; "
        "gap closure vs oracle median {gc}\n".format(
            t1=summary["top1_above_threshold"],
            t1s=summary["top1_strict_above_threshold"],
            vis=summary["top1_visible"],
            t3=summary["top3_above_threshold"],
            n=summary["single_above_threshold"],
            thr=100 * summary["detectable_nrmse"],
            fa=summary["false_alarm_rate"],
            nc=summary["clean_cases"],
            ng=summary["clean_no_gap_rate"],
            pf=summary["pair_found"],
            pe=summary["param_error_median"],
            gc=summary["gap_closure_vs_oracle_median"],
        )
    )
    for name, figures in families.items():
        sys.stdout.write(
            f"  family {name:<15} {figures['cases']:3d} cases: top-1 {figures['top1_above_threshold']} on "
            f"{figures['single_above_threshold']} above the threshold, false alarms "
            f"{figures['false_alarm_rate']} of {figures['clean_cases']} clean "
            f"(no_gap {figures['clean_no_gap_rate']})"
            + (
                f", effect named beside a model-form difference {figures['model_form_effect_named']} "
                f"of {figures['model_form_cases']}"
                if figures["model_form_cases"]
                else ""
            )
            + "\n"
        )
    json_path = getattr(args, "json", None)
    if json_path:
        document = {"summary": summary, "cases": [dataclasses.asdict(r) for r in results]}
        Path(json_path).write_text(json.dumps(document, indent=1, default=str) + "\n")
    return summary


def _case_path(folder: Path, index: int) -> Path:
    return folder / "cases" / f"{index:03d}.json"


def write_case(folder: Path, index: int, result: CaseResult) -> None:
    """One finished case's result, written whole or not at all (a rename), so a stop loses none."""
    path = _case_path(folder, index)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(".json.partial")
    partial.write_text(json.dumps(dataclasses.asdict(result), indent=1) + "\n", encoding="utf-8")
    partial.replace(path)


def resume_folder(folder: Path, settings: dict[str, Any], names: list[str]) -> dict[int, CaseResult]:
    """The finished cases kept in ``folder`` by a run with the same ``settings``, by case index;
    a new folder is made ready. A folder made with other settings, or holding a result that is
    not this case set's, is refused (``ConfigError``): its cases would be another benchmark's."""
    marker = folder / "bench.json"
    where = str(marker)
    if not marker.exists():
        if folder.exists() and any(folder.iterdir()):
            raise ConfigError(str(folder), "not empty and not a gap benchmark's folder (no bench.json)")
        folder.mkdir(parents=True, exist_ok=True)
        marker.write_text(json.dumps(settings, indent=1) + "\n", encoding="utf-8")
        return {}
    try:
        made_with = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise ConfigError(where, f"cannot be read: {err}") from None
    if made_with != settings:
        raise ConfigError(where, f"made with {made_with}, not {settings}: use another --out folder")
    kept: dict[int, CaseResult] = {}
    fields = {f.name for f in dataclasses.fields(CaseResult)}
    for index, name in enumerate(names):
        path = _case_path(folder, index)
        if not path.exists():
            continue
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            result = CaseResult(**{key: value for key, value in data.items() if key in fields})
        except (OSError, ValueError, TypeError) as err:
            raise ConfigError(str(path), f"not a case result: {err}") from None
        if result.case != name:
            raise ConfigError(str(path), f"holds case {result.case!r}, where this case set has {name!r}")
        if result.error:
            continue  # a case that raised (the machine's memory, a file system) is run again
        kept[index] = result
    return kept
