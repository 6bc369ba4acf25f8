"""The reproduction's studies, in order, and the run that executes them.

One study is one paper figure (or the steady-state laws): it runs its simulations and returns the
figure's data and the rows it checks. ``run_studies`` executes the studies of one plant or of both,
reporting progress after each, and draws no figures itself (``hil_plant.reproduce.report`` does).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

from hil_plant.reproduce.results import Row, StudyResult
from hil_plant.reproduce.runs import Plant
from hil_plant.rigs import get_rig, rig_names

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


def reproducible_rigs() -> tuple[str, ...]:
    """The rigs that declare paper studies (``Rig.reproduce``), in name order."""
    return tuple(name for name in rig_names() if get_rig(name).reproduce is not None)


def studies(only: str | None = None) -> list[Study]:
    """The studies of rig ``only`` (every rig with studies when None), in the papers' figure order.

    A rig's ``Reproduction.studies`` names a module with ``STUDIES`` (label, function of a context)
    and ``make_context(plant)``: one context per rig, made on first use, so the operating points
    several figures share are solved once and a rig is loaded only if a study needs it.
    """
    known = reproducible_rigs()
    if only is not None and only not in known:
        raise ValueError(f"only must be one of {known}, got {only!r}")
    found: list[Study] = []
    for name in known if only is None else (only,):
        reproduction = get_rig(name).reproduce
        assert reproduction is not None
        module = importlib.import_module(reproduction.studies)
        context: list[Any] = []

        def shared(module: Any = module, context: list[Any] = context, name: str = name) -> Any:
            if not context:
                context.append(module.make_context(Plant.load(name)))
            return context[0]

        for label, fn in module.STUDIES:
            found.append(Study(name, label, _bound(fn, shared)))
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
