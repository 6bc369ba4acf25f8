"""The fits of a stage, fanned out: in this process, in forked processes, or as tasks on a Dask
cluster.

The fits of a stage are independent: each fits one set of effects with the nominal parameters
free, from its own start, on the same fit windows, and is scored on the same held-out data. What
they share travels once (``FitJobs``); a fit is named by its index among the jobs, and one job
function (``fit_job``) runs it wherever it runs:

- in-process, one after the other, when there is one worker, one job, or this process is itself a
  daemonic worker (a benchmark case's process, which may not have children);
- in ``Options.workers`` forked processes: a fork inherits the compiled plant and the evaluator's
  reference trajectories, so only the indices go out and the entries come back;
- with ``Options.scheduler``, as tasks on that Dask cluster (``hil_plant.campaign.engine``): the
  shared part is sent to every worker once (the evaluator rebuilt there, ``Evaluator.__reduce__``).

The entries come back in the jobs' order whichever way they ran.
"""

from __future__ import annotations

import dataclasses
import logging
import multiprocessing
import pickle
import queue
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from hil_plant.gap.effects import FitParam, PlantEffect
from hil_plant.gap.evaluate import Evaluator, Segment, Window
from hil_plant.gap.fit import fit
from hil_plant.gap.options import Options
from hil_plant.gap.rank import Entry, held_out_score
from hil_plant.gap.regimes import BoolArray

_LOG = logging.getLogger(__name__)

#: One fit: the effects fitted together, and the values its fit starts from.
Job = tuple[list[PlantEffect], dict[str, float]]

#: How often, in seconds, the forked fits' results are polled for a worker that died.
_POLL_S = 1.0


@dataclass(frozen=True)
class FitJobs:
    """What every fit of a stage shares, and the fits themselves."""

    evaluator: Evaluator
    windows: Sequence[Window]
    nominal_params: Sequence[FitParam]
    held_segments: Sequence[Segment]
    floors: dict[str, float]
    regimes: Sequence[dict[str, BoolArray]]
    options: Options
    jobs: tuple[Job, ...]


def fit_job(index: int, context: FitJobs) -> Entry:
    """Fit job ``index``: its effects' parameters and the nominal ones, the effects' fixed values
    held; scored on the held-out data."""
    effects, start = context.jobs[index]
    params = [p for e in effects for p in e.params]
    unique: dict[str, FitParam] = {}
    for p in [*params, *context.nominal_params]:
        unique.setdefault(p.name, p)
    fixed: dict[str, float] = {}
    for e in effects:
        fixed.update(e.fixed)
    result = fit(
        context.evaluator,
        context.windows,
        list(unique.values()),
        start=start,
        fixed=fixed,
        max_nfev=context.options.max_nfev,
    )
    _LOG.debug(
        "fit %s: cost %.6g -> %.6g in %d evaluations (%s): %s",
        [e.effect_id for e in effects], result.start_cost, result.cost, result.nfev, result.message,
        {k: round(float(v), 6) for k, v in result.values.items()},
    )  # fmt: skip
    values = result.all_values
    held = held_out_score(context.evaluator, context.held_segments, values, context.floors, context.regimes)
    effect_names = {p.name for p in params}
    return Entry(
        effects=tuple(e.effect_id for e in effects),
        params={k: v for k, v in values.items() if k in effect_names},
        ci=dict(result.ci),
        nominal={k: v for k, v in values.items() if k not in effect_names},
        held_out=held,
        fit_cost=result.cost,
        fit_start_cost=result.start_cost,
        fit_budget_spent=result.budget_spent,
    )


def fit_all(context: FitJobs, advance: Callable[[], None]) -> list[Entry]:
    """Every job's entry, in the jobs' order (module docstring); ``advance`` as each is done."""
    options = context.options
    count = len(context.jobs)
    if options.scheduler is not None and count:
        return _on_cluster(context, options.scheduler, advance)
    workers = min(options.workers, count)
    if workers > 1 and not multiprocessing.current_process().daemon:
        return _in_forked_processes(context, workers, advance)
    entries = []
    for index in range(count):
        entries.append(fit_job(index, context))
        advance()
    return entries


def _in_forked_processes(context: FitJobs, workers: int, advance: Callable[[], None]) -> list[Entry]:
    """The jobs on ``workers`` forked processes, each taking the next index as it is free.

    A worker that dies (killed, out of memory) ends the stage with an error, not a wait for its fit;
    an error in a fit is raised here."""
    fork = multiprocessing.get_context("fork")
    tasks: Any = fork.SimpleQueue()
    results: Any = fork.Queue()
    for index in range(len(context.jobs)):
        tasks.put(index)
    for _ in range(workers):
        tasks.put(None)  # one stop for each worker
    # the context goes with the fork, not through a pipe: nothing of it is pickled
    processes = [
        fork.Process(target=_serve, args=(context, tasks, results), daemon=True) for _ in range(workers)
    ]
    for process in processes:
        process.start()
    entries: dict[int, Entry] = {}
    try:
        while len(entries) < len(context.jobs):
            try:
                index, entry, error = pickle.loads(results.get(timeout=_POLL_S))
            except queue.Empty:
                lost = [p.exitcode for p in processes if p.exitcode not in (None, 0)]
                if lost:
                    raise RuntimeError(f"a fit's worker process ended with exit code {lost[0]}") from None
                continue
            if error is not None:
                raise error
            entries[index] = entry
            advance()
    finally:
        for process in processes:
            if len(entries) < len(context.jobs):
                process.terminate()
            process.join()
    return [entries[i] for i in range(len(context.jobs))]


def _serve(context: FitJobs, tasks: Any, results: Any) -> None:
    """A forked worker: fit the indices it takes until the stop; each outcome goes back pickled
    here, so that one that cannot be pickled is an error the stage raises, not a lost fit."""
    while (index := tasks.get()) is not None:
        try:
            outcome: tuple[Entry | None, Exception | None] = (fit_job(index, context), None)
        except Exception as err:  # the stage raises it: the worker goes on to the stop
            outcome = (None, err)
        try:
            message = pickle.dumps((index, *outcome))
        except Exception as err:
            message = pickle.dumps(
                (index, None, RuntimeError(f"fit {index}: its outcome does not pickle: {err}"))
            )
        results.put(message)


def _on_cluster(context: FitJobs, scheduler: str, advance: Callable[[], None]) -> list[Entry]:
    """The jobs as tasks on the Dask cluster at ``scheduler``."""
    from hil_plant.campaign.engine import Engine

    # a fit on a worker runs in-process: no pool of its own, no second cluster
    shared = dataclasses.replace(
        context, options=dataclasses.replace(context.options, scheduler=None, workers=1)
    )
    count = len(context.jobs)
    entries: dict[int, Entry] = {}
    with Engine(scheduler, where="diagnose") as engine:
        scattered = engine.client.scatter(shared, broadcast=True)
        for index, entry, error in engine.unordered(fit_job, range(count), context=scattered):
            if error is not None or entry is None:
                raise RuntimeError(f"fit {index} was lost on the cluster: {error}")
            entries[index] = entry
            advance()
    return [entries[i] for i in range(count)]
