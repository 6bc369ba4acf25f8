"""The reproduction's studies, in order, and the run that executes them.

One study is one paper figure (or the steady-state laws): it runs its simulations and returns the
figure's data and the rows it checks. ``run_studies`` executes the studies of one plant or of both,
reporting progress after each, and draws no figures itself (``hil_plant.reproduce.report`` does).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

from hil_plant.reproduce import dasgupta, hancu
from hil_plant.reproduce.results import Row, StudyResult
from hil_plant.reproduce.runs import Plant

PLANTS = ("hst", "cylinder")

ProgressFn = Callable[[int, int, str], None]
T = TypeVar("T")


@dataclass(frozen=True)
class Study:
    """A study of one plant: its label (the progress line) and how to run it."""

    plant: str
    label: str
    run: Callable[[], StudyResult]


@dataclass(frozen=True)
class StudyOutcome:
    study: Study
    result: StudyResult


def _bound(fn: Callable[[T], StudyResult], argument: Callable[[], T]) -> Callable[[], StudyResult]:
    """``fn`` with its argument made on first use (a plant is loaded only if a study needs it)."""
    return lambda: fn(argument())


def studies(only: str | None = None) -> list[Study]:
    """The studies of plant ``only`` (both plants when None), in the papers' figure order."""
    if only is not None and only not in PLANTS:
        raise ValueError(f"only must be one of {PLANTS}, got {only!r}")
    found: list[Study] = []
    if only in (None, "hst"):
        # one context: the operating points several figures share are solved once
        context: list[dasgupta.HstContext] = []

        def hst_context() -> dasgupta.HstContext:
            if not context:
                context.append(dasgupta.HstContext(Plant.load("hst")))
            return context[0]

        for label, hst_fn in dasgupta.STUDIES:
            found.append(Study("hst", label, _bound(hst_fn, hst_context)))
    if only in (None, "cylinder"):
        plants: list[Plant] = []

        def cylinder() -> Plant:
            if not plants:
                plants.append(Plant.load("cylinder"))
            return plants[0]

        for label, cyl_fn in hancu.STUDIES:
            found.append(Study("cylinder", label, _bound(cyl_fn, cylinder)))
    return found


def run_studies(only: str | None = None, progress: ProgressFn | None = None) -> list[StudyOutcome]:
    """Run every study of ``only`` (or of both plants); ``progress(k, n, label)`` before each."""
    selected = studies(only)
    outcomes = []
    for k, study in enumerate(selected, start=1):
        if progress is not None:
            progress(k, len(selected), study.label)
        outcomes.append(StudyOutcome(study, study.run()))
    return outcomes


def all_rows(outcomes: list[StudyOutcome]) -> list[Row]:
    rows = [row for outcome in outcomes for row in outcome.result.rows]
    ids = [row.id for row in rows]
    duplicates = sorted({i for i in ids if ids.count(i) > 1})
    if duplicates:
        raise ValueError(f"duplicate row ids: {', '.join(duplicates)}")
    return rows
