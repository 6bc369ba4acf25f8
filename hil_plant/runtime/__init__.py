"""hil_plant.runtime: clocks, the fixed-rate scheduler and the real-time plant loop.

======================  ==========================================================================
module                  idea
======================  ==========================================================================
``clock``               ``WallClock`` and the lockstep ``SimulatedClock``
``scheduler``           ``FixedRateScheduler``: absolute deadlines, lateness, overruns
``stats``               constant-memory duration histograms
``realtime``            ``apply_realtime``: SCHED_FIFO, mlockall, gc, timer slack
``loop``                ``PlantLoop``: the deadlines and the frames in order, composing the four below
``pipeline``            ``FramePipeline``: one frame, rx -> decode -> supervise -> hooks -> step -> tx
``link``                ``BusLink``: receive and send, the receive filter, bus loss, reconnection
``plant_state``         ``PlantStateMachine``: Init, Running, Safe, Paused, Fault; bench commands
``problems``            ``LoopProblems``: what failed without stopping the loop, counted
``hooks``               ``FrameHooks``: the loop's hook points (fault injection)
``supervision``         ``RxTimeoutSupervisor``: command overdue -> safe state
``settings``            ``LoopSettings``: the ``bus`` section of a plant config
``recorder``            ``RunRecorder``: frames.log (candump -L), signals.csv, summary.json
``status``              ``StatusLine``: the live one-line status on a terminal
======================  ==========================================================================

Names are imported lazily (PEP 562): ``from hil_plant.runtime.clock import WallClock`` does not pull
in the solver, numba or cantools.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS: dict[str, str] = {
    "Clock": "clock",
    "WallClock": "clock",
    "SimulatedClock": "clock",
    "FixedRateScheduler": "scheduler",
    "Frame": "scheduler",
    "DurationHistogram": "stats",
    "SchedulerStats": "stats",
    "RealtimeRequest": "realtime",
    "RealtimeReport": "realtime",
    "apply_realtime": "realtime",
    "PlantLoop": "loop",
    "FramePipeline": "pipeline",
    "BusLink": "link",
    "PlantStateMachine": "plant_state",
    "LoopProblems": "problems",
    "FrameHooks": "hooks",
    "RxTimeoutSupervisor": "supervision",
    "LoopSettings": "settings",
    "RunRecorder": "recorder",
    "StatusLine": "status",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module_name = _EXPORTS.get(name)
    if module_name is None:
        raise AttributeError(f"module 'hil_plant.runtime' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"hil_plant.runtime.{module_name}"), name)
    globals()[name] = value
    return value
