"""The first run of a plant compiles it with numba (5-10 s); say so, and where the cache lives.

numba keeps what it compiled on disk (``cache=True``): in ``NUMBA_CACHE_DIR`` when that is set,
else in ``__pycache__`` beside ``hil_plant/solver/rosenbrock.py``; every later process loads it in
a fraction of a second. ``compile_with_notice`` compiles (or loads) a plant's step before the
run needs it and writes a line before and after when the compile actually happens: when the
cache holds no index for the plant's step, or (a stale cache, a changed model) when loading took
longer than ``SLOW_LOAD_S``.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

from hil_plant.models.base import PlantModel
from hil_plant.solver import rosenbrock
from hil_plant.solver.simulate import _compiled, compiled_for

__all__ = ["SLOW_LOAD_S", "cache_dir", "compile_with_notice", "needs_compile"]

#: Loading a plant from numba's cache takes well under this; longer means it compiled.
SLOW_LOAD_S = 2.0


def cache_dir() -> Path:
    """Where numba caches hil_plant's compiled solver."""
    configured = os.environ.get("NUMBA_CACHE_DIR")
    if configured:
        return Path(configured)
    return Path(rosenbrock.__file__).resolve().parent / "__pycache__"


def needs_compile(model: PlantModel, batch: bool = False) -> bool:
    """True when this process has not compiled the plant and numba's cache has no index for its
    frame step (and, with ``batch``, its batch loop)."""
    if model.name in _compiled:
        return False
    compiled = rosenbrock.specialise(model.name, model.derivative, model.outputs)  # lazy: compiles nothing
    try:
        functions = (compiled.step_frame, compiled.simulate_frames) if batch else (compiled.step_frame,)
        indexes = [Path(f._cache._cache_file._index_path) for f in functions]
    except AttributeError:  # another numba's cache layout: say nothing beforehand, time it instead
        return False
    return not all(index.exists() for index in indexes)


def compile_with_notice(
    model: PlantModel, say: Callable[[str], None], warm_batch: Callable[[], object] | None = None
) -> float:
    """Compile or load the plant's frame step now, and with ``warm_batch`` (a one-frame batch run)
    its batch loop too; the seconds it took. ``say`` gets the notices."""
    if model.name in _compiled:
        return 0.0
    announced = needs_compile(model, batch=warm_batch is not None)
    if announced:
        say(
            f"compiling the {model.name} model with numba: first run only, 5-30 s "
            f"(cache: {cache_dir()}; NUMBA_CACHE_DIR moves it)"
        )
    started = time.perf_counter()
    compiled_for(model)
    if warm_batch is not None:
        warm_batch()
    took_s = time.perf_counter() - started
    if announced:
        say(f"compiled the {model.name} model in {took_s:.1f} s; later runs load it from the cache")
    elif took_s > SLOW_LOAD_S:
        say(f"compiled the {model.name} model in {took_s:.1f} s (the numba cache in {cache_dir()} was stale)")
    return took_s
