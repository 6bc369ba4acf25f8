"""A whole campaign, as ``hil-plant campaign`` runs it: expand, skip what is done, run the rest on
the engine, write each point as it finishes, then the table, the report and the summary.

``run_campaign`` returns the summary (what ``--json`` prints). Points already in ``DIR`` are not run
again, except those that recorded an error; a KeyboardInterrupt writes the table and report of what
finished, then goes on up.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hil_plant.campaign.engine import Engine
from hil_plant.campaign.expand import Point, expand
from hil_plant.campaign.point import PointOutput, PointTask, run_point
from hil_plant.campaign.report import worst_first, write_report
from hil_plant.campaign.spec import CampaignSpec
from hil_plant.campaign.store import CampaignStore, write_results
from hil_plant.errors import ConfigError
from hil_plant.progress import ProgressBar

__all__ = ["WORST_SHOWN", "point_task", "record_of", "run_campaign", "run_serial"]

#: the worst points the summary lists
WORST_SHOWN = 5


def point_task(spec: CampaignSpec, point: Point) -> PointTask:
    return PointTask(
        point.point_id, spec.produce, spec.config, point.case, point.controller, point.faults,
        point.params, spec.plots, spec.duration_s, spec.readings, spec.held_out_fraction,
    )  # fmt: skip


def record_of(point: Point, output: PointOutput) -> dict[str, Any]:
    """A finished point as ``DIR/points/<id>.json`` holds it."""
    return {
        "id": point.point_id,
        "index": point.index,
        "inputs": point.inputs,
        "params": point.params,
        "passed": output.passed,
        "error": output.error,
        "worst_ratio": output.worst_ratio,
        "worst_criterion": output.worst_criterion,
        "failures": output.failures,
        "outputs": output.outputs,
        "run": output.run,
    }


def run_serial(spec: CampaignSpec, points: list[Point]) -> list[dict[str, Any]]:
    """Every point run here, one after the other, no engine: the reference a cluster must match."""
    return [record_of(p, run_point(point_task(spec, p))) for p in points]


def run_campaign(
    spec: CampaignSpec,
    out_dir: str | Path,
    scheduler: str | None = None,
    workers: int | None = None,
    limit: int | None = None,
    progress: ProgressBar | None = None,
    on_point: Callable[[dict[str, Any], Engine], None] | None = None,
) -> dict[str, Any]:
    """Run the campaign (module docstring); the summary."""
    if limit is not None and limit < 1:
        raise ConfigError("--limit", f"must be at least 1, got {limit}")
    engine = Engine(scheduler, workers)  # bad --workers/--scheduler end here, before DIR is made
    started = time.perf_counter()
    points = expand(spec)
    total = len(points)
    wanted = points[:limit] if limit is not None else points
    store = CampaignStore(out_dir, spec)
    known = {p.point_id for p in points}
    records = {k: v for k, v in store.finished().items() if k in known}
    # a wanted point that raised is run again: its error may have been the machine's (memory, a
    # file system); until it finishes again its old record stands, in the table too
    todo = [p for p in wanted if p.point_id not in records or records[p.point_id].get("error")]
    by_id = {p.point_id: p for p in todo}
    resumed = len(wanted) - len(todo)
    lost: list[str] = []
    ran = 0
    n_workers = 0
    if progress is not None:
        progress.total = max(len(todo), 1)
    try:
        if todo:
            if progress is not None:
                where = f"the scheduler at {scheduler}" if scheduler else "a local Dask cluster"
                progress.say(f"campaign: {len(todo)} points to run; starting {where}")
            with engine:
                n_workers = engine.n_workers
                if progress is not None:
                    progress.say(
                        f"campaign: {n_workers} workers; waiting for the first point (each worker "
                        "compiles the plant before its first run: tens of seconds)"
                    )
                tasks = [point_task(spec, p) for p in todo]
                for task, output, error in engine.unordered(run_point, tasks):
                    point = by_id[task.point_id]
                    if error is not None or output is None:
                        lost.append(f"{point.point_id} ({type(error).__name__}: {error})")
                    else:
                        record = record_of(point, output)
                        store.write_point(record, output.files)
                        records[point.point_id] = record
                        ran += 1
                        if on_point is not None:
                            on_point(record, engine)
                    if progress is not None:
                        verdict = "pass" if records.get(point.point_id, {}).get("passed") else "FAIL"
                        progress.update(ran + len(lost), f"{point.point_id} {verdict}", force=False)
    finally:
        if progress is not None:
            progress.close()
        summary = _summary(
            spec, out_dir, records, total, len(wanted), ran, resumed, lost, n_workers, scheduler
        )
        summary["wall_s"] = round(time.perf_counter() - started, 2)
        finished = list(records.values())
        summary["results"] = str(write_results(out_dir, finished))
        summary["report"] = str(write_report(out_dir, spec, finished, summary))
    return summary


def _summary(
    spec: CampaignSpec,
    out_dir: str | Path,
    records: dict[str, dict[str, Any]],
    total: int,
    wanted: int,
    ran: int,
    resumed: int,
    lost: list[str],
    n_workers: int,
    scheduler: str | None,
) -> dict[str, Any]:
    finished = list(records.values())
    passed = sum(1 for r in finished if r.get("passed"))
    errors = sum(1 for r in finished if r.get("error"))
    worst = [
        {
            "id": r["id"],
            "passed": r["passed"],
            "worst_criterion": r.get("worst_criterion"),
            "worst_ratio": r.get("worst_ratio"),
            "inputs": r["inputs"],
            "failures": r.get("failures", [])[:3],
            "error": r.get("error"),
            "report": r.get("report"),
        }
        for r in worst_first(finished)[:WORST_SHOWN]
    ]
    return {
        "campaign": spec.name,
        "spec": spec.path,
        "produce": spec.produce,
        "out": str(out_dir),
        "points_total": total,
        "points_wanted": wanted,
        "finished": len(finished),
        "ran": ran,
        "resumed": resumed,
        "lost": lost,
        "passed": passed,
        "failed": len(finished) - passed,
        "errors": errors,
        "pass_rate": round(passed / len(finished), 4) if finished else None,
        "workers": n_workers,
        "scheduler": scheduler or "local",
        "worst": worst,
    }
