"""The diagnosis's fits fanned out to forked processes (``hil_plant.gap.fanout``): the entries come
back in the jobs' order whichever worker fitted them, a fit that raises ends the stage with its
error, and a worker that dies ends it too instead of leaving the stage waiting for its fit. The fit
itself is stood in (a fork inherits the stand-in): what is tested is the fan-out."""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import pytest

import hil_plant.gap.fanout as fanout
from hil_plant.gap.options import Options
from hil_plant.gap.rank import Entry, HeldOut


def _jobs(count: int, workers: int) -> fanout.FitJobs:
    nothing: Any = None
    jobs: tuple[fanout.Job, ...] = tuple(([], {"index": float(k)}) for k in range(count))
    return fanout.FitJobs(nothing, [], [], [], {}, [], Options(quiet=True, workers=workers), jobs)


def _entry(index: int, context: fanout.FitJobs) -> Entry:
    held = HeldOut({"speed_rad_s": 0.01 * index}, {}, 0.01 * index, 0.0, np.zeros(1))
    return Entry((f"effect_{index}",), dict(context.jobs[index][1]), {}, {}, held, 1.0, 2.0)


def test_forked_fits_come_back_in_the_jobs_order(monkeypatch: pytest.MonkeyPatch) -> None:
    parent = os.getpid()
    fitted_in: list[int] = []

    def fit(index: int, context: fanout.FitJobs) -> Entry:
        entry = _entry(index, context)
        entry.notes.append(str(os.getpid()))
        return entry

    monkeypatch.setattr(fanout, "fit_job", fit)
    entries = fanout.fit_all(_jobs(7, 3), lambda: fitted_in.append(1))
    assert [e.params["index"] for e in entries] == [float(k) for k in range(7)]
    assert len(fitted_in) == 7
    assert all(e.notes[0] != str(parent) for e in entries)  # each fitted in a worker


def test_one_worker_fits_in_this_process(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(fanout, "fit_job", lambda index, context: _entry(index, context))
    calls: list[int] = []
    monkeypatch.setattr(fanout, "_in_forked_processes", lambda *a: calls.append(1))
    entries = fanout.fit_all(_jobs(3, 1), lambda: None)
    assert [e.effects for e in entries] == [("effect_0",), ("effect_1",), ("effect_2",)]
    assert not calls


def test_a_fit_that_raises_in_a_worker_ends_the_stage_with_its_error(monkeypatch: pytest.MonkeyPatch) -> None:
    def fit(index: int, context: fanout.FitJobs) -> Entry:
        if index == 2:
            raise ValueError("the plant diverged")
        return _entry(index, context)

    monkeypatch.setattr(fanout, "fit_job", fit)
    with pytest.raises(ValueError, match="the plant diverged"):
        fanout.fit_all(_jobs(4, 2), lambda: None)


def test_a_worker_that_dies_ends_the_stage(monkeypatch: pytest.MonkeyPatch) -> None:
    def fit(index: int, context: fanout.FitJobs) -> Entry:
        if index == 1:
            os._exit(3)  # as a worker killed for its memory would end
        return _entry(index, context)

    monkeypatch.setattr(fanout, "fit_job", fit)
    with pytest.raises(RuntimeError, match="exit code 3"):
        fanout.fit_all(_jobs(3, 2), lambda: None)
