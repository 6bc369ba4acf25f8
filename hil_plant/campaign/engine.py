"""Dask as the engine of campaigns and benchmarks: independent tasks, streamed back as they finish.

Without a scheduler address, an embedded ``dask.distributed.LocalCluster``: worker processes (one
thread each: a point is single-threaded numpy and numba, and the GIL would serialise threads), as
many as ``workers`` (default: the machine's cores), no dashboard. With an address
(``tcp://host:8786``), the client of an existing cluster; its workers need hil_plant installed and
the spec's files at the same paths.

Each task is submitted with ``retries`` (a task that raised is run again) and ``pure=False`` (a
fresh key: a point run twice is run twice, never taken from another run's memory). A worker that
dies takes its tasks with it; the scheduler gives them to the others, and a task whose workers died
``distributed.scheduler.allowed-failures`` times (3) comes back as an error (``KilledWorker``),
recorded by the caller as a lost task, not as a result.

dask and distributed are the ``campaign`` extra (``pip install 'hil_plant[campaign]'``): without
them only the commands that need them fail, and say so.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Callable, Iterable, Iterator
from types import TracebackType
from typing import Any, TypeVar

from hil_plant.errors import ConfigError

__all__ = ["DEFAULT_RETRIES", "Engine", "engine_available"]

T = TypeVar("T")
R = TypeVar("R")

DEFAULT_RETRIES = 2
#: how long a client waits for the scheduler at ``--scheduler`` before it says it cannot reach it
CONNECT_TIMEOUT_S = 20.0
MISSING = "needs dask and distributed (pip install 'hil_plant[campaign]')"


def engine_available() -> bool:
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


class Engine:
    """A Dask client for the duration of a ``with`` block (module docstring)."""

    def __init__(
        self, scheduler: str | None = None, workers: int | None = None, where: str = "campaign"
    ) -> None:
        if workers is not None and workers < 1:
            raise ConfigError("--workers", f"must be at least 1, got {workers}")
        if scheduler is not None and workers is not None:
            raise ConfigError(
                "--workers", "is for the embedded cluster: the cluster at --scheduler has its own"
            )
        self.scheduler = scheduler
        self.workers = workers if workers is not None else (os.cpu_count() or 1)
        self.where = where
        self.client: Any = None
        self._cluster: Any = None

    def __enter__(self) -> Engine:
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise ConfigError(self.where, MISSING) from None
        if self.scheduler is None:
            self._cluster = LocalCluster(
                n_workers=self.workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                # the scheduler serves /health and /metrics even without its dashboard: on a free
                # port, so that two campaigns on one machine do not fight over 8787
                scheduler_kwargs={"dashboard_address": ":0"},
                silence_logs=logging.ERROR,
            )
            self.client = Client(self._cluster)
        else:
            try:
                self.client = Client(self.scheduler, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError, ValueError) as err:
                raise ConfigError("--scheduler", f"cannot reach {self.scheduler}: {err}") from None
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        # a Ctrl-C must not leave worker processes behind, nor hang on a cluster that went away
        if self.client is not None:
            with contextlib.suppress(Exception):
                self.client.close()
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close()
        self.client = None
        self._cluster = None

    @property
    def n_workers(self) -> int:
        if self.client is None:
            return 0
        return len(self.client.scheduler_info(n_workers=-1).get("workers", {}))

    def unordered(
        self,
        function: Callable[..., R],
        items: Iterable[T],
        retries: int = DEFAULT_RETRIES,
        **shared: Any,
    ) -> Iterator[tuple[T, R | None, BaseException | None]]:
        """``(item, result, None)`` or ``(item, None, error)`` for every item, as each finishes;
        ``shared`` are keyword arguments of every call (a scattered future is resolved on the worker)."""
        from distributed import as_completed

        assert self.client is not None, "use the engine in a with block"
        listed = list(items)
        # one map, not a submit per item: the tasks go to the scheduler in one message
        futures = self.client.map(function, listed, pure=False, retries=retries, **shared)
        pending = dict(zip(futures, listed, strict=True))
        try:
            # with_results: the results come back in batches as they finish, not one round trip each
            for future, result in as_completed(futures, with_results=True, raise_errors=False):
                item = pending.pop(future)
                if future.status == "finished":
                    yield item, result, None
                else:  # a lost task (KilledWorker) or one that raised on every try
                    yield item, None, _error_of(result)
                future.release()
        finally:
            if pending:
                with contextlib.suppress(Exception):
                    self.client.cancel(list(pending))

    def ordered(
        self, function: Callable[[T], R], items: Iterable[T], retries: int = DEFAULT_RETRIES
    ) -> list[R]:
        """Every item's result in the items' order; an error of any task is raised."""
        listed = list(items)
        slots: dict[int, R] = {}
        for index, result, error in self.unordered(_Indexed(function), list(enumerate(listed)), retries):
            if error is not None:
                raise error
            slots[index[0]] = result  # type: ignore[assignment]
        return [slots[i] for i in range(len(listed))]


def _error_of(result: Any) -> BaseException:
    """The exception of a failed future's result: distributed gives (type, exception, traceback)
    for an error and the CancelledError itself for a cancelled task."""
    if isinstance(result, BaseException):
        return result
    if isinstance(result, tuple) and len(result) == 3 and isinstance(result[1], BaseException):
        return result[1]
    return RuntimeError(f"task failed: {result!r}")


class _Indexed:
    """``function`` on the item of an ``(index, item)`` pair (a picklable wrapper)."""

    def __init__(self, function: Callable[[Any], Any]) -> None:
        self.function = function

    def __call__(self, pair: tuple[int, Any]) -> Any:
        return self.function(pair[1])
