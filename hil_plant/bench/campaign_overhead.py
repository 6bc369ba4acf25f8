"""``hil-plant bench campaign-overhead``: what the engine costs a campaign per point.

``--points N`` empty points (a task that returns its argument) go through the campaign engine
(``hil_plant.campaign.engine.Engine.unordered``: submit with retries, ``pure=False``, stream back
with ``as_completed``), on an embedded LocalCluster of ``--workers`` processes or the cluster at
``--scheduler``. A warm-up of as many points as workers comes first, so the figure leaves out the
cluster's start (reported apart as ``startup_s``). The figures: the wall time of the N points over
N (``per_point_ms``: what the campaign pays per point, the engine's throughput), and the same times
the workers (``per_point_worker_ms``: what each point costs a worker, the figure to hold against
Dask's documented overhead of about 1 ms per task; dask.org's "Best practices" and
distributed's "Efficiency" pages put it at around 1 ms, some 200 us of it the scheduler's).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from hil_plant.errors import ConfigError

#: Dask's documentation: "each task suffers around 1ms of overhead"
DASK_DOCUMENTED_MS_PER_TASK = 1.0


def empty_point(value: int) -> int:
    """A point that does nothing: all that is left is the engine's cost."""
    return value


def run_overhead_bench(args: argparse.Namespace) -> dict[str, Any]:
    from hil_plant.campaign.engine import Engine

    points = int(getattr(args, "points", 1000))
    if points < 1:
        raise ConfigError("--points", f"must be at least 1, got {points}")
    scheduler = getattr(args, "scheduler", None)
    workers = getattr(args, "workers", None)
    started = time.perf_counter()
    with Engine(scheduler, None if scheduler else (workers or 2), where="bench campaign-overhead") as engine:
        n_workers = engine.n_workers
        warm = list(engine.unordered(empty_point, range(max(n_workers, 1))))
        startup_s = time.perf_counter() - started
        clock = time.perf_counter()
        results = [
            result for _, result, error in engine.unordered(empty_point, range(points)) if error is None
        ]
        wall_s = time.perf_counter() - clock
    if len(results) != points or len(warm) != max(n_workers, 1):
        raise ConfigError("bench campaign-overhead", f"{points - len(results)} empty points were lost")
    per_point_ms = 1000.0 * wall_s / points
    return {
        "points": points,
        "workers": n_workers,
        "scheduler": scheduler or "local",
        "startup_s": round(startup_s, 3),
        "wall_s": round(wall_s, 3),
        "per_point_ms": round(per_point_ms, 3),
        "per_point_worker_ms": round(per_point_ms * n_workers, 3),
        "dask_documented_ms_per_task": DASK_DOCUMENTED_MS_PER_TASK,
    }
